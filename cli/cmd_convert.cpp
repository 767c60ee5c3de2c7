// dmap convert: scene / mesh / mask / grid -> .vdb or .nvdb, with an error report.
#include "cli/commands.h"

#include "core/levelset/error_metrics.h"
#include "core/base/errors.h"
#include "core/levelset/nano.h"
#include "cli/build.h"
#include "cli/batch.h"
#include "cli/build_progress.h"
#include "vdbio/atomic_file.h"
#include "vdbio/nvdb_file.h"
#include "vdbio/vdb_direct.h"
#include "vdbio/vdb_file.h"

#include <tbb/global_control.h>

#include <chrono>
#include <iostream>

namespace dmap::cli {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

nlohmann::json errorJson(const ErrorStats& e, double bound) {
    return {{"max_abs_voxels", e.maxAbsVoxels}, {"mean_abs_voxels", e.meanAbsVoxels},
            {"samples", e.samples}, {"bound_voxels", bound}};
}

/// The request itself, before any input is read: the output is not the input and
/// --encoding suits the output's format.
void checkRequest(const ConvertArgs& a, GridFileKind outKind) {
    std::error_code ec;
    if (std::filesystem::exists(a.input, ec) && std::filesystem::equivalent(a.input, a.output, ec))
        throw UserError(a.output.string() + ": the output would overwrite the input");
    if (!a.codec.empty()) {
        parseNvdbCodec(a.codec);
        if (outKind != GridFileKind::Nvdb)
            throw UserError("--codec " + a.codec + " is a NanoVDB file codec; write a .nvdb file (a .vdb keeps its own compression)");
    }
    if (!a.build.encoding) return;
    const Encoding e = *a.build.encoding;
    if (outKind == GridFileKind::Vdb && isNanoOnly(e))
        throw UserError(std::string("--encoding ") + toString(e) + " is a NanoVDB encoding; write a .nvdb file, or use float or half for .vdb");
    if (outKind == GridFileKind::Nvdb && e == Encoding::Half)
        throw UserError("--encoding half is a .vdb storage; for .nvdb use float, fp16 or fp8");
}

/// Every object's encoding resolved against the output before the heavy work.
void checkObjectEncodings(const ConvertArgs& a, const Scene& scene, GridFileKind outKind) {
    for (const auto& o : scene.objects) {
        const Encoding e = a.build.encoding ? *a.build.encoding : o.encoding;
        if (outKind == GridFileKind::Vdb && isNanoOnly(e))
            throw UserError(a.input.string() + ": object \"" + o.name + "\" asks for encoding " + toString(e) + ", which needs a .nvdb output");
        if (outKind == GridFileKind::Nvdb && e == Encoding::Half)
            throw UserError(a.input.string() + ": object \"" + o.name + "\" asks for encoding half, which needs a .vdb output");
    }
}

/// The grids to write, in the output's format.
struct OutputGrids {
    GridFileKind kind;
    openvdb::GridPtrVec vdb;
    std::vector<NanoHandle> nano;
};

/// Encodes one built grid for the output, measures its error where an exact
/// source exists, and returns its report entry; source blocks ("mesh", "mask")
/// also go to the top level of `report` for the first grid that has them.
nlohmann::json encodeGrid(BuiltObject& b, OutputGrids& out, nlohmann::json& report, bool quiet) {
    const auto tEnc = Clock::now();
    nlohmann::json g;
    g["name"] = b.name;
    g["encoding"] = toString(b.encoding);
    g["voxel_size"] = b.voxelSize;
    g["half_width"] = b.halfWidth;
    const uint64_t activeVoxels = b.grid ? b.grid->activeVoxelCount() : b.nano->gridMetaData()->activeVoxelCount();
    g["active_voxels"] = activeVoxels;
    const double bound = errorBoundVoxels(b.encoding, b.halfWidth, b.voxelSize);
    std::optional<ErrorStats> err;
    ExactDistance exact;
    if (b.exact) {
        const AnalyticSdf sdf = *b.exact;
        exact = [sdf](const Vec3d& p) { return sdf.distance(p); };
    }
    if (out.kind == GridFileKind::Nvdb) {
        // Analytic sources arrive as NanoVDB grids, measured on their stored values.
        NanoHandle h = b.nano ? std::move(*b.nano) : toNano(*b.grid, b.encoding);
        b.nano.reset();
        if (exact) err = b.storedError ? *b.storedError : measureNanoError(*b.grid, h, exact);
        b.extra.erase("error"); // measured on the float grid, not what is stored
        if (!exact && b.measureStored)
            if (const auto stored = fromNano(h)) b.extra["error"] = b.measureStored(*stored);
        g["memory_bytes"] = h.size();
        out.nano.push_back(std::move(h));
    } else {
        // Analytic float/half grids arrive measured by the sampler itself.
        if (exact && !b.extra.contains("error")) err = measureGridError(*b.grid, b.encoding, exact);
        g["memory_bytes"] = b.grid->memUsage();
        b.grid->setSaveFloatAsHalf(b.encoding == Encoding::Half);
        // A half .vdb stores rounded values: a mesh's or mask's error is measured on them.
        if (!exact && b.measureStored && b.encoding == Encoding::Half) {
            const openvdb::FloatGrid::Ptr stored = b.grid->deepCopy();
            for (auto it = stored->tree().beginValueOn(); it; ++it) it.setValue(float(openvdb::math::half(*it)));
            b.extra["error"] = b.measureStored(*stored);
        }
    }
    double maxErr = -1;
    if (err) {
        g["error"] = errorJson(*err, bound);
        maxErr = err->maxAbsVoxels;
    } else if (b.extra.contains("error")) {
        g["error"] = b.extra["error"];
        if (exact) g["error"]["bound_voxels"] = bound;
        maxErr = b.extra["error"].value("max_abs_voxels", -1.0);
    } else {
        g["error"] = nullptr;
    }
    b.stages.emplace_back("encode", since(tEnc));
    nlohmann::json stages = nlohmann::json::object();
    for (const auto& [name, s] : b.stages) stages[name] = s;
    g["stages"] = stages;
    g["seconds"] = b.seconds + since(tEnc);
    g["source"] = b.sourceDescription;
    // A single-grid input's report has its source block at the top level too.
    for (auto it = b.extra.begin(); it != b.extra.end(); ++it) {
        if (it.key() == "error") continue;
        g[it.key()] = it.value();
        if (!report.contains(it.key())) report[it.key()] = it.value();
    }
    if (out.kind == GridFileKind::Vdb) {
        const AnalyticSdf* ref = b.exact ? &*b.exact : b.reference ? &*b.reference : nullptr;
        stampMetadata(*b.grid, b.sourceDescription, b.halfWidth, maxErr, ref ? shapeJson(ref->params()) : std::string());
        out.vdb.push_back(b.grid);
    }
    if (!quiet) {
        std::cerr << "dmap: " << b.name << ": " << activeVoxels << " active voxels, " << toString(b.encoding);
        if (err) std::cerr << ", max error " << err->maxAbsVoxels << " voxels (bound " << bound << ")";
        std::cerr << ", " << g["seconds"].get<double>() << " s\n";
    }
    return g;
}

/// One input's conversion, checked: every check before any work (the output is
/// not the input, the encodings suit it, the outputs can be written).
struct ConvertJob {
    ConvertArgs args;
    OutputGrids out;
    Scene scene;
};

ConvertJob prepareJob(const ConvertArgs& a) {
    ConvertJob j{a, OutputGrids{gridFileKind(a.output), {}, {}}, {}};
    checkRequest(a, j.out.kind);
    j.args.build.nanoOutput = j.out.kind == GridFileKind::Nvdb;
    j.scene = sceneForInput(a.input, a.flags);
    if (j.scene.objects.empty()) throw UserError(a.input.string() + ": the scene has no objects to convert");
    checkObjectEncodings(a, j.scene, j.out.kind);
    std::vector<OutputFile> outputs{{"-o", a.output}};
    if (!a.report.empty()) outputs.push_back({"--report", a.report});
    checkOutputs(outputs, inputFiles(a.input, j.scene));
    return j;
}

/// Builds, encodes and writes one job's grids; its report.
/// t0: when the command started (the report's seconds include its checks).
nlohmann::json convertJob(ConvertJob& job, Clock::time_point t0 = Clock::now()) {
    const ConvertArgs& a = job.args;
    const Scene& scene = job.scene;
    OutputGrids& out = job.out;
    nlohmann::json report;
    report["command"] = "convert";
    report["input"] = a.input.string();
    report["output"] = a.output.string();
    report["dmap_version"] = DMAP_VERSION;
    report["threads"] = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    nlohmann::json grids = nlohmann::json::array();
    nlohmann::json warnings = nlohmann::json::array();

    const auto buildStart = Clock::now();
    const BuildProgress progress("convert", a.quiet);
    for (const auto& o : scene.objects) {
        for (BuiltObject& b : buildObject(o, a.build)) {
            checkEncodingRange(b.encoding, b.halfWidth * b.voxelSize);
            for (const auto& w : b.warnings) {
                warn(w);
                warnings.push_back(w);
            }
            grids.push_back(encodeGrid(b, out, report, a.quiet));
        }
    }
    const double buildSeconds = since(buildStart);

    const auto tWrite = Clock::now();
    if (out.kind == GridFileKind::Vdb) {
        writeVdb(a.output, out.vdb);
        std::error_code ec;
        report["file_bytes"] = std::filesystem::file_size(a.output, ec);
    } else {
        // The 8-bit and 16-bit maps are for size: compressed unless asked otherwise
        // (Blosc: smaller and faster than zip here, docs/performance.md).
        bool quantised = false;
        for (const auto& h : out.nano) quantised |= nanoEncoding(h) == Encoding::Fp8 || nanoEncoding(h) == Encoding::Fp16;
        const NvdbCodec codec = !a.codec.empty() ? parseNvdbCodec(a.codec) : quantised ? NvdbCodec::Blosc : NvdbCodec::None;
        report["codec"] = toString(codec);
        report["file_bytes"] = writeNvdb(a.output, out.nano, codec);
    }
    long long active = 0;
    for (const auto& g : grids) active += g["active_voxels"].get<long long>();
    report["file_bytes_per_active_voxel"] = active > 0 ? report["file_bytes"].get<double>() / double(active) : 0.0;
    report["stages"] = {{"build", buildSeconds}, {"write", since(tWrite)}};
    report["grids"] = grids;
    report["warnings"] = warnings;
    report["seconds"] = since(t0);
    return report;
}

/// The output exists and reads back whole: --skip-existing leaves it.
bool completeOutput(const std::filesystem::path& p) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p, ec)) return false;
    try {
        if (gridFileKind(p) == GridFileKind::Vdb) return vdbFileComplete(p);
        return !readNvdb(p).empty();
    } catch (const std::exception&) {
        return false;
    }
}

int runBatch(const ConvertArgs& a) {
    const auto t0 = Clock::now();
    const OutputPattern pattern(a.output.string(), "-o");
    if (pattern.hasFrame()) throw UserError("-o " + a.output.string() + ": convert has no frames; use {name}");
    std::vector<Job> all;
    std::vector<std::string> names;
    for (size_t i = 0; i < a.inputs.size(); ++i) {
        Job j;
        j.input = i;
        j.output = pattern.expand(inputName(a.inputs[i]), 0);
        all.push_back(j);
        names.push_back(a.inputs[i].string());
    }
    checkDistinctOutputs(all, names, pattern, "-o");
    const Shard shard = a.shard.empty() ? Shard{} : parseShard(a.shard);
    const std::vector<Job> mine = shardJobs(all, shard);
    // Every job of this shard checked (inputs parsed, outputs writable) before any work.
    std::vector<ConvertJob> jobs;
    nlohmann::json skipped = nlohmann::json::array();
    for (const Job& j : mine) {
        ConvertArgs one = a;
        one.input = a.inputs[j.input];
        one.output = j.output;
        one.report.clear();
        if (a.skipExisting && completeOutput(j.output)) {
            skipped.push_back({{"input", one.input.string()}, {"output", j.output.string()}});
            continue;
        }
        jobs.push_back(prepareJob(one));
    }
    // No job may write what another reads (its input or the files it names).
    std::vector<std::filesystem::path> allInputs;
    for (const ConvertJob& j : jobs)
        for (const auto& f : inputFiles(j.args.input, j.scene)) allInputs.push_back(f);
    for (size_t i = 0; i < a.inputs.size(); ++i) allInputs.push_back(a.inputs[i]);
    for (const ConvertJob& j : jobs) checkOutputs({{"-o", j.args.output}}, allInputs);
    if (!a.report.empty()) checkOutputs({{"--report", a.report}}, allInputs);
    nlohmann::json reports = nlohmann::json::array();
    uint64_t bytes = 0, voxels = 0;
    for (size_t k = 0; k < jobs.size(); ++k) {
        if (!a.quiet)
            std::cerr << "dmap convert: [" << k + 1 << "/" << jobs.size() << "] " << jobs[k].args.input.string() << " -> "
                      << jobs[k].args.output.string() << "\n";
        nlohmann::json r = convertJob(jobs[k]);
        bytes += r["file_bytes"].get<uint64_t>();
        for (const auto& g : r["grids"]) voxels += g["active_voxels"].get<uint64_t>();
        reports.push_back(std::move(r));
        openvdb::GridPtrVec().swap(jobs[k].out.vdb); // the grids are written: free them
        std::vector<NanoHandle>().swap(jobs[k].out.nano);
    }
    const double seconds = since(t0);
    if (!a.quiet)
        std::cerr << "dmap convert: " << reports.size() << " converted, " << skipped.size() << " skipped (complete), shard "
                  << shard.index << "/" << shard.count << " of " << all.size() << " input(s), " << seconds << " s\n";
    if (a.report.empty()) return 0;
    nlohmann::json report;
    report["command"] = "convert";
    report["batch"] = true;
    report["dmap_version"] = DMAP_VERSION;
    report["shard"] = {{"index", shard.index}, {"count", shard.count}, {"jobs", all.size()}};
    report["jobs"] = reports;
    report["skipped"] = skipped;
    report["totals"] = {{"converted", reports.size()}, {"skipped", skipped.size()}, {"file_bytes", bytes},
                        {"active_voxels", voxels}, {"seconds", seconds}};
    report["seconds"] = seconds;
    writeJsonReport(a.report, report);
    return 0;
}

} // namespace

int runConvert(const ConvertArgs& a) {
    const auto t0 = Clock::now();
    const std::vector<std::filesystem::path> inputs = a.inputs.empty() ? std::vector<std::filesystem::path>{a.input} : a.inputs;
    ConvertArgs one = a;
    one.inputs = inputs;
    // One input and a plain path: the path as given (braces and all), as before batches.
    const std::string o = a.output.string();
    const bool fields = o.find("{name}") != std::string::npos || o.find("{frame") != std::string::npos;
    if (inputs.size() > 1 || fields || !a.shard.empty() || a.skipExisting) return runBatch(one);
    one.input = inputs[0];
    ConvertJob job = prepareJob(one);
    const nlohmann::json report = convertJob(job, t0);
    if (!a.report.empty()) writeJsonReport(a.report, report);
    return 0;
}


} // namespace dmap::cli
