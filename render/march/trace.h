// render/march/trace.h: the debug-pixel trace as a policy type. The marcher and
// the renderer report each step as trace(write), write(std::ostream&) printing
// one line; NoTrace drops it at compile time, so a render has no tracing branch.
#pragma once

#include <ostream>

namespace dmap::detail {

/// Tracing off: every report is an empty inline call; its text is never formed.
struct NoTrace {
    template <class Write>
    void operator()(Write&&) const {}
};

/// Tracing to a stream (--debug-pixel, serial).
struct StreamTrace {
    std::ostream* os;
    template <class Write>
    void operator()(Write&& write) const {
        write(*os);
    }
};

} // namespace dmap::detail
