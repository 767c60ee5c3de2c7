// Scene JSON (vdbio/scene_file.h): the text as `dmap convert s.json` parses it.
#include "fuzz_util.h"
#include "vdbio/scene_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    return dmap::fuzz::run([&] { dmap::parseSceneText(text, dmap::fuzz::scratch(), "fuzz.json"); });
}
