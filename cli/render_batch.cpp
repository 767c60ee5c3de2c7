// dmap render: every input at every frame of its animation (or --frames),
// written through the -o / --png patterns (batch.h). Each input is built or read
// once and its acceleration structures prepared once; a frame then costs its
// rays and its write. --shard renders a fixed subset of the (input, frame) jobs,
// --skip-existing leaves complete outputs alone, SIGINT / SIGTERM leave no partial
// file (vdbio/atomic_file.h).
#include "cli/batch.h"
#include "cli/build_progress.h"
#include "cli/render_frame.h"

#include "core/base/errors.h"
#include "core/scene/animation.h"
#include "vdbio/atomic_file.h"
#include "vdbio/exr_io.h"
#include "vdbio/png_io.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <mutex>
#include <sstream>

namespace dmap::cli {
namespace {

using Clock = std::chrono::steady_clock;
using json = nlohmann::json;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// One input of the batch, parsed (not built): its scene and frames.
struct InputPlan {
    std::filesystem::path path;
    std::string name;
    Scene scene;
    FrameRange frames;    ///< the frames rendered
    FrameRange animation; ///< the scene's frames, which place an orbit's angles
};

struct Plan {
    std::vector<InputPlan> inputs;
    std::vector<Job> jobs;  ///< this shard's
    size_t allJobs = 0;
    Shard shard;
    bool batch = false;     ///< a batch report (several jobs, frames or a shard) rather than one render's
};

InputPlan planInput(const RenderArgs& a, const std::filesystem::path& path, const std::optional<FrameSpec>& frames) {
    InputPlan in;
    in.path = path;
    in.name = inputName(path);
    if (inputKind(path) == InputKind::Grid) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(path, ec)) throw UserError(path.string() + ": no such file");
    } else {
        in.scene = sceneForInput(path, a.flags);
    }
    if (frames) in.frames = FrameRange{frames->start, frames->end, frames->step};
    else if (in.scene.frames) in.frames = *in.scene.frames;
    in.animation = in.scene.frames ? *in.scene.frames : in.frames;
    return in;
}

/// Parses every input and the patterns, lists every (input, frame) job and keeps
/// this shard's. Throws UserError before anything is built or written.
Plan makePlan(const RenderArgs& a) {
    Plan p;
    const OutputPattern out(a.output.string(), "-o");
    const std::optional<OutputPattern> png = a.png.empty() ? std::nullopt : std::optional(OutputPattern(a.png.string(), "--png"));
    std::optional<FrameSpec> frames;
    if (!a.frames.empty()) frames = parseFrames(a.frames);
    std::vector<Job> all;
    std::vector<std::string> names;
    for (const auto& path : a.inputs) {
        p.inputs.push_back(planInput(a, path, frames));
        const InputPlan& in = p.inputs.back();
        names.push_back(in.path.string());
        p.batch |= bool(in.scene.frames);
        for (int f : frameList(in.frames)) {
            Job j;
            j.input = p.inputs.size() - 1;
            j.frame = f;
            j.output = out.expand(in.name, f);
            if (png) j.png = png->expand(in.name, f);
            checkOutputPath(j.output, ".exr", "-o");
            if (png) checkOutputPath(j.png, ".png", "--png");
            all.push_back(j);
        }
    }
    checkDistinctOutputs(all, names, out, "-o");
    if (png) checkDistinctOutputs(all, names, *png, "--png");
    for (const Job& j : all)
        if (!j.png.empty() && j.png.lexically_normal() == j.output.lexically_normal())
            throw UserError("-o and --png name the same file, " + j.output.string());
    p.shard = a.shard.empty() ? Shard{} : parseShard(a.shard);
    p.allJobs = all.size();
    p.jobs = shardJobs(all, p.shard);
    // Every output of this shard's jobs and the report, checked before any work.
    std::vector<std::filesystem::path> inputs;
    for (const InputPlan& in : p.inputs)
        for (const auto& f : inputFiles(in.path, in.scene)) inputs.push_back(f);
    for (const Job& j : p.jobs) {
        std::vector<OutputFile> o{{"-o", j.output}};
        if (!j.png.empty()) o.push_back({"--png", j.png});
        if (!a.report.empty()) o.push_back({"--report", a.report});
        checkOutputs(o, inputs);
    }
    p.batch |= all.size() > 1 || frames || !a.shard.empty();
    return p;
}

/// The image size a job of this input renders at (the scene's, or --res).
std::pair<int, int> imageSize(const InputPlan& in, const RenderRequest& q) {
    return q.res ? *q.res : std::make_pair(in.scene.image.width, in.scene.image.height);
}

/// The job's outputs exist, read back whole, at the expected size: --skip-existing
/// leaves them. A truncated or corrupt file is rendered again.
bool complete(const Job& j, std::pair<int, int> size) {
    try {
        const ExrContents c = readExr(j.output);
        if (c.width != size.first || c.height != size.second || !c.channels.count("R")) return false;
        if (!j.png.empty()) {
            int w = 0, h = 0;
            readPng(j.png, w, h);
            if (w != size.first || h != size.second) return false;
        }
        return true;
    } catch (const std::exception&) {
        return false;
    }
}

std::string duration(double s) {
    std::ostringstream o;
    if (s < 60) o << std::fixed << std::setprecision(1) << s << " s";
    else o << int(s / 60) << " min " << int(std::fmod(s, 60.0)) << " s";
    return o.str();
}

/// Progress on stderr. On a terminal one live line (frames done of total, the
/// frame's per cent, ETA, Mrays/s); in a log one plain line per frame, and per
/// 10 % of a frame that runs for more than a few seconds. --quiet: nothing.
class Progress {
public:
    Progress(bool quiet, size_t frames) : mQuiet(quiet), mTty(!quiet && isatty(2)), mFrames(frames) {}

    std::function<void(double)> frame(size_t k, const std::string& label) {
        if (mQuiet) return {};
        mFrameStart = Clock::now();
        mDecile = 0;
        return [this, k, label](double f) {
            std::lock_guard<std::mutex> lock(mMutex);
            const double t = since(mFrameStart);
            if (mTty) {
                const double perFrame = mDone ? mSeconds / mDone : (f > 0 ? t / f : 0.0);
                const double eta = perFrame * double(mFrames - k - 1) + (f > 0 ? t * (1.0 - f) / f : perFrame);
                std::cerr << "\rdmap render: frame " << k + 1 << "/" << mFrames << " " << label << " " << int(f * 100.0 + 0.5)
                          << "%, ETA " << duration(eta) << (mMrays > 0 ? ", " + rate() : std::string()) << "   "
                          << std::flush;
            } else if (t > 5.0 && int(f * 10.0) > mDecile) {
                mDecile = int(f * 10.0);
                std::cerr << "dmap render: frame " << k + 1 << "/" << mFrames << " " << label << " " << mDecile * 10 << "%\n";
            }
        };
    }

    /// After frame k: the batch's line for it (with `line`) or nothing.
    void done(double seconds, double mrays, const std::string& line) {
        ++mDone;
        mSeconds += seconds;
        mMrays = mrays;
        if (mTty) std::cerr << "\r" << std::string(78, ' ') << "\r";
        if (!mQuiet && !line.empty()) std::cerr << line << "\n";
    }

private:
    std::string rate() const {
        std::ostringstream o;
        o << std::fixed << std::setprecision(1) << mMrays << " Mrays/s";
        return o.str();
    }
    const bool mQuiet, mTty;
    const size_t mFrames;
    size_t mDone = 0;
    double mSeconds = 0.0, mMrays = 0.0;
    Clock::time_point mFrameStart;
    int mDecile = 0;
    std::mutex mMutex;
};

/// The batch report's entry for one prepared input.
json inputReport(const InputPlan& in, const PreparedInput& p) {
    json j;
    j["input"] = in.path.string();
    j["seconds"] = p.seconds;
    json st = json::object();
    for (const auto& [k, v] : p.stages) st[k] = v;
    j["stages"] = st;
    j["objects"] = p.objects.size();
    j["warnings"] = p.warnings;
    return j;
}

/// Totals over the rendered frames of a batch report.
json totals(const json& frames, const json& inputs, size_t skipped, double seconds) {
    double render = 0.0, write = 0.0, frameSeconds = 0.0, prepare = 0.0;
    long long rays = 0;
    for (const auto& f : frames) {
        render += f["stages"]["render"].get<double>();
        write += f["stages"]["write"].get<double>();
        frameSeconds += f["seconds"].get<double>();
        rays += f["rays"].get<long long>();
    }
    for (const auto& i : inputs) prepare += i["seconds"].get<double>();
    return {{"frames", frames.size()}, {"skipped", skipped}, {"prepare_seconds", prepare},
            {"frame_seconds", frameSeconds}, {"render_seconds", render}, {"write_seconds", write},
            {"rays", rays}, {"rays_per_second", render > 0 ? double(rays) / render : 0.0}, {"seconds", seconds}};
}

std::string frameLine(size_t k, size_t n, const RenderArgs& one, int frame, const FrameResult& f) {
    const RenderStats& s = f.rr.stats;
    std::ostringstream o;
    o << "dmap render: frame " << k + 1 << "/" << n << " " << inputName(one.input) << "@" << frame << " -> "
      << one.output.string() << ": " << std::fixed << std::setprecision(3) << f.seconds << " s, render "
      << s.seconds << " s, " << std::setprecision(1) << (s.seconds > 0 ? s.rays / s.seconds / 1e6 : 0.0) << " Mrays/s";
    for (const auto& ob : s.objects)
        if (ob.analytic && ob.hits)
            o << ", " << ob.name << " normal error mean " << std::setprecision(3) << ob.normalErrorDeg.mean << " deg";
    return o.str();
}

/// --debug-pixel: one input, the first frame, traced to stdout; nothing written.
int debugOnePixel(const RenderArgs& a, const Plan& p, const RenderRequest& q) {
    if (p.inputs.size() != 1) throw UserError("--debug-pixel traces one input; " + std::to_string(p.inputs.size()) + " given");
    const InputPlan& in = p.inputs[0];
    RenderArgs one = a;
    one.input = in.path;
    PreparedInput prep = prepareInput(one, in.scene);
    const int frame = in.frames.start;
    moveObjects(prep, frame);
    const Camera camera = frameCamera(one, prep.scene, q, prep.objects, frame, in.animation);
    debugPixel(prep.objects, camera, renderSettings(one, prep.scene, q), q.debugPixel->first, q.debugPixel->second,
               std::cout);
    return 0;
}

} // namespace

int runRender(const RenderArgs& a) {
    const auto t0 = Clock::now();
    const RenderRequest q = parseRequest(a);
    RenderArgs forPlan = a;
    if (!a.debugPixel.empty() && a.output.empty()) forPlan.output = "debug.exr";
    const Plan p = makePlan(forPlan);
    if (q.debugPixel) return debugOnePixel(a, p, q);

    Progress progress(a.quiet, p.jobs.size());
    json inputs = json::array(), frames = json::array(), skippedJobs = json::array();
    json single; // the one-render report
    size_t k = 0;
    for (size_t i = 0; i < p.inputs.size(); ++i) {
        const InputPlan& in = p.inputs[i];
        std::vector<Job> todo;
        for (const Job& j : p.jobs) {
            if (j.input != i) continue;
            if (a.skipExisting && complete(j, imageSize(in, q))) {
                skippedJobs.push_back({{"input", in.path.string()}, {"frame", j.frame}, {"output", j.output.string()}});
                ++k;
            } else {
                todo.push_back(j);
            }
        }
        if (todo.empty()) continue;
        RenderArgs one = a;
        one.input = in.path;
        PreparedInput prep = [&] {
            const BuildProgress building("render", a.quiet);
            return prepareInput(one, in.scene);
        }();
        inputs.push_back(inputReport(in, prep));
        RenderCache cache; // acceleration structures, built by the first frame
        for (const Job& j : todo) {
            one.output = j.output;
            one.png = j.png;
            const std::string label = in.name + "@" + std::to_string(j.frame);
            const FrameResult f = renderFrame(one, prep, q, j.frame, in.animation, cache, progress.frame(k, label));
            const double mrays = f.rr.stats.seconds > 0 ? f.rr.stats.rays / f.rr.stats.seconds / 1e6 : 0.0;
            if (p.batch) {
                frames.push_back(frameReport(one, f, prep, j.frame));
                progress.done(f.seconds, mrays, frameLine(k, p.jobs.size(), one, j.frame, f));
            } else {
                const double seconds = since(t0);
                single = renderReport(one, f, prep, seconds);
                progress.done(f.seconds, mrays, "");
                if (!a.quiet) printSummary(one, f, seconds);
            }
            ++k;
        }
    }
    const double seconds = since(t0);
    if (p.batch && !a.quiet)
        std::cerr << "dmap render: " << frames.size() << " frame(s) rendered, " << skippedJobs.size()
                  << " skipped (complete), shard " << p.shard.index << "/" << p.shard.count << " of " << p.allJobs
                  << " job(s), total " << seconds << " s\n";
    if (a.report.empty()) return 0;
    if (!p.batch && !single.is_null()) {
        writeJsonReport(a.report, single);
        return 0;
    }
    json report;
    report["command"] = "render";
    report["batch"] = true;
    report["dmap_version"] = DMAP_VERSION;
    report["shard"] = {{"index", p.shard.index}, {"count", p.shard.count}, {"jobs", p.allJobs}};
    report["inputs"] = inputs;
    report["frames"] = frames;
    report["skipped"] = skippedJobs;
    report["totals"] = totals(frames, inputs, skippedJobs.size(), seconds);
    report["seconds"] = seconds;
    writeJsonReport(a.report, report);
    return 0;
}

} // namespace dmap::cli
