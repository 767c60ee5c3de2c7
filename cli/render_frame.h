// render_frame.h: the parts of dmap render that one frame needs (cmd_render.cpp),
// shared by the loop over a batch's inputs and frames (render_batch.cpp).
#pragma once

#include "cli/commands.h"

#include <nlohmann/json.hpp>

#include <functional>
#include <optional>
#include <utility>

namespace dmap {
class ExrZipChunks;
}

namespace dmap::cli {

/// The flags that need parsing, checked before any input is read.
struct RenderRequest {
    AovFlags aov;
    std::optional<std::pair<int, int>> res;
    std::optional<std::pair<int, int>> debugPixel;
};
RenderRequest parseRequest(const RenderArgs& a);

/// "-o" / "--png" FILE: the extension is `ext`, its folder exists, it is no folder.
void checkOutputPath(const std::filesystem::path& p, const std::string& ext, const std::string& flag);

/// An input ready for any number of frames: its objects built or read once.
struct PreparedInput {
    Scene scene;                      ///< a one-object scene for mesh and mask inputs; empty for grid files
    std::vector<RenderObject> objects;
    std::vector<size_t> source;       ///< per object: its scene object, or npos (grid files)
    std::vector<Vec3d> restCenter;    ///< per object: its world box's centre at rest (the default pivot)
    nlohmann::json warnings = nlohmann::json::array();
    Stages stages;                    ///< read / build / to_nano
    double seconds = 0.0;
};

/// Builds or reads a.input (parsed already into `scene` unless it is a grid file).
PreparedInput prepareInput(const RenderArgs& a, Scene scene);

/// Places every moving object of `in` where it is at `frame`.
void moveObjects(PreparedInput& in, int frame);

/// One rendered and written frame.
struct FrameResult {
    RenderResult rr;
    RenderSettings rs;
    Camera camera;
    Stages stages;                    ///< motion / render / write
    int threads = 1;
    double seconds = 0.0;
};

/// Renders `frame` of the prepared input (camera and object motion at that
/// frame; `range` is the animation's frames) to a.output and a.png.
/// progress: fraction of the frame done (worker threads, serialised), or empty.
FrameResult renderFrame(const RenderArgs& a, PreparedInput& in, const RenderRequest& q, int frame,
                        const FrameRange& range, RenderCache& cache, std::function<void(double)> progress);

/// The single-frame report (the fields of a report of one still render).
nlohmann::json renderReport(const RenderArgs& a, const FrameResult& f, const PreparedInput& in, double seconds);
/// A frame's entry in a batch report.
nlohmann::json frameReport(const RenderArgs& a, const FrameResult& f, const PreparedInput& in, int frame);
/// The summary on stderr of one frame's render.
void printSummary(const RenderArgs& a, const FrameResult& f, double seconds);

/// The camera at `frame`: the scene's (animated or still), then the flags.
Camera frameCamera(const RenderArgs& a, const Scene& scene, const RenderRequest& q, const std::vector<RenderObject>& objects,
                   int frame, const FrameRange& range);
RenderSettings renderSettings(const RenderArgs& a, const Scene& scene, const RenderRequest& q);

} // namespace dmap::cli
