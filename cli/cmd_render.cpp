// dmap render: placeholder until the renderer lands (issue 3).
#include "commands.h"

#include "core/errors.h"

namespace dmap::cli {

int runRender(const RenderArgs& a) {
    throw UserError(a.input.string() + ": rendering is not available in this build yet");
}

} // namespace dmap::cli
