// dmap sweep: convert (and render) over the product of knob values, each run in
// a forked child (so its peak memory is its own) measured as its report measures
// it, the median of --repeat runs kept; one CSV row per setting, then the plots
// (sweep_plot.py).
#include "cli/commands.h"

#include "core/base/errors.h"
#include "core/grid/encoding.h"

#include <tbb/global_control.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

namespace dmap::cli {
namespace {

using json = nlohmann::json;

/// A knob, and whether convert and render take it.
struct Knob {
    const char* name;
    bool convert, render;
};
constexpr Knob kKnobs[] = {
    {"voxel-size", true, true}, {"resolution", true, true}, {"encoding", true, true}, {"half-width", true, true},
    {"method", true, true},     {"normals", false, true},   {"samples", false, true}, {"threads", true, true},
};

const Knob& knob(const std::string& name) {
    for (const Knob& k : kKnobs)
        if (name == k.name) return k;
    std::string valid;
    for (const Knob& k : kKnobs) valid += (valid.empty() ? "" : ", ") + std::string(k.name);
    throw UserError("--vary " + name + ": unknown knob; valid: " + valid);
}

/// One run's arguments: what convert and render take, as their flags would set them.
struct RunArgs {
    BuildOptions build;
    InputFlags flags;
    std::string normals;
    std::optional<int> samples;
    int threads = 0; ///< 0: all cores
};

double knobNumber(const std::string& knobName, const std::string& v, double lo, double hi, bool integer) {
    try {
        size_t n = 0;
        const double x = std::stod(v, &n);
        if (n == v.size() && std::isfinite(x) && x >= lo && x <= hi && (!integer || x == std::floor(x))) return x;
    } catch (const std::exception&) {
    }
    std::ostringstream s;
    s << "--vary " << knobName << ": \"" << v << "\" is not valid; valid: " << (integer ? "integers" : "numbers")
      << " in [" << lo << ", " << hi << "]";
    throw UserError(s.str());
}

/// Sets knob `name` to `v` in r (UserError for a value the knob does not take).
void applyKnob(const std::string& name, const std::string& v, RunArgs& r) {
    if (name == "voxel-size") r.build.voxelSize = knobNumber(name, v, 1e-300, 1e300, false);
    else if (name == "resolution") r.build.resolution = int(knobNumber(name, v, 1, 1 << 20, true));
    else if (name == "encoding") r.build.encoding = parseEncoding(v, "--vary encoding");
    else if (name == "half-width") r.build.halfWidth = knobNumber(name, v, 0.5, 256, false);
    else if (name == "method") r.flags.method = v;
    else if (name == "normals") r.normals = v;
    else if (name == "samples") r.samples = int(knobNumber(name, v, 1, 4096, true));
    else if (name == "threads") r.threads = int(knobNumber(name, v, 1, 4096, true));
}

struct Axis {
    std::string knob;
    std::vector<std::string> values;
};

std::vector<Axis> parseVary(const std::vector<std::string>& vary) {
    std::vector<Axis> axes;
    for (const std::string& v : vary) {
        const size_t eq = v.find('=');
        if (eq == std::string::npos || eq + 1 >= v.size())
            throw UserError("--vary \"" + v + "\" must be KNOB=V1,V2,... (e.g. voxel-size=0.1,0.05)");
        Axis a{v.substr(0, eq), splitOn(v.substr(eq + 1), ',')};
        knob(a.knob);
        for (const auto& x : a.values) {
            if (x.empty()) throw UserError("--vary \"" + v + "\": an empty value");
            RunArgs check;
            applyKnob(a.knob, x, check); // every value is checked before any run
        }
        for (const Axis& b : axes)
            if (b.knob == a.knob) throw UserError("--vary " + a.knob + " is given twice");
        axes.push_back(a);
    }
    if (axes.empty()) throw UserError("sweep needs at least one --vary KNOB=V1,V2,...");
    return axes;
}

/// Runs `command` in a child process (this process forked, no other program
/// started), its stderr appended to `log`; its exit status (dmap's: 0, 1 bad
/// input, 2 internal error) and peak memory (KiB, the child's alone).
int runChild(const std::function<int()>& command, int threads, long& maxRssKb, const std::filesystem::path& log) {
    std::cerr << std::flush;
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("sweep: fork failed");
    if (pid == 0) {
        int code = 2;
        try {
            if (!std::freopen(log.c_str(), "a", stderr) || !std::freopen("/dev/null", "w", stdout)) _exit(2);
            std::unique_ptr<tbb::global_control> control;
            if (threads > 0)
                control = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
            code = command();
        } catch (const UserError& e) {
            std::cerr << "dmap: error: " << e.what() << "\n";
            code = 1;
        } catch (const std::exception& e) {
            std::cerr << "dmap: internal error: " << e.what() << "\n";
        }
        std::fflush(stderr);
        _exit(code);
    }
    int status = 0;
    struct rusage ru {};
    if (wait4(pid, &status, 0, &ru) != pid) throw std::runtime_error("sweep: wait failed");
    maxRssKb = ru.ru_maxrss;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// A number at a JSON pointer, or NaN.
double at(const json& j, const std::string& pointer) {
    const json::json_pointer p(pointer);
    if (!j.contains(p) || !j.at(p).is_number()) return std::nan("");
    return j.at(p).get<double>();
}

double median(std::vector<double> v) {
    v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// The measured columns, JSON pointers into the convert / render reports.
const std::vector<std::pair<std::string, std::string>> kConvertColumns = {
    {"convert_seconds", "/seconds"},
    {"build_seconds", "/stages/build"},
    {"write_seconds", "/stages/write"},
    {"active_voxels", "/grids/0/active_voxels"},
    {"memory_bytes", "/grids/0/memory_bytes"},
    {"error_max_voxels", "/grids/0/error/max_abs_voxels"},
    {"error_mean_voxels", "/grids/0/error/mean_abs_voxels"},
    {"net_error_mean_voxels", "/mask/net_error/mean_abs_voxels"},
    {"crossing_error_mean_voxels", "/mask/crossing_error/mean_abs_voxels"},
    {"sign_agreement_boundary", "/mask/sign_agreement_boundary"},
};
const std::vector<std::pair<std::string, std::string>> kRenderColumns = {
    {"render_seconds", "/render_seconds"},
    {"render_total_seconds", "/seconds"},
    {"rays_per_second", "/rays_per_second"},
    {"normal_error_mean_deg", "/objects/0/normal_error_deg/mean"},
    {"normal_error_p95_deg", "/objects/0/normal_error_deg/p95"},
    {"hit_error_mean_voxels", "/objects/0/hit_error_voxels/mean"},
    {"irregular_fraction", "/objects/0/irregular_fraction"},
};

/// The arguments of one setting.
RunArgs argsOf(const std::vector<Axis>& axes, const std::vector<size_t>& pick) {
    RunArgs r;
    for (size_t i = 0; i < axes.size(); ++i) applyKnob(axes[i].knob, axes[i].values[pick[i]], r);
    return r;
}

} // namespace

int runSweep(const SweepArgs& a) {
    const std::vector<Axis> axes = parseVary(a.vary);
    if (a.repeat < 1 || a.repeat > 100) throw UserError("--repeat must be 1..100");
    std::error_code ec;
    std::filesystem::create_directories(a.output, ec);
    if (!std::filesystem::is_directory(a.output)) throw UserError("-o " + a.output.string() + ": cannot create the folder");
    bool render = a.render;
    for (const Axis& ax : axes) render |= !knob(ax.knob).convert;
    const std::string ext = [&] {
        for (const Axis& ax : axes)
            if (ax.knob == "encoding")
                for (const auto& v : ax.values)
                    if (v == "fp16" || v == "fp8") return std::string(".nvdb");
        return std::string(".vdb");
    }();
    size_t settings = 1;
    for (const Axis& ax : axes) settings *= ax.values.size();
    if (settings > 10000) throw UserError("sweep: " + std::to_string(settings) + " settings; at most 10000");

    const std::filesystem::path csvPath = a.output / "sweep.csv", log = a.output / "sweep.log";
    std::ofstream csv(csvPath);
    csv.precision(10);
    csv << "# dmap sweep of " << a.input.string() << ": every value the median of " << a.repeat << " run(s)\n";
    for (const Axis& ax : axes) csv << ax.knob << ",";
    csv << "status";
    for (const auto& c : kConvertColumns) csv << "," << c.first;
    csv << ",file_bytes,convert_peak_kb";
    if (render) {
        for (const auto& c : kRenderColumns) csv << "," << c.first;
        csv << ",render_peak_kb";
    }
    csv << "\n";

    std::vector<size_t> pick(axes.size(), 0);
    for (size_t s = 0; s < settings; ++s) {
        for (size_t i = 0, r = s; i < axes.size(); ++i) {
            pick[i] = r % axes[i].values.size();
            r /= axes[i].values.size();
        }
        std::map<std::string, std::vector<double>> cols;
        int status = 0;
        for (int rep = 0; rep < a.repeat && status == 0; ++rep) {
            const RunArgs run = argsOf(axes, pick);
            const std::string stem = "run" + std::to_string(s);
            ConvertArgs conv;
            conv.input = a.input;
            conv.output = a.output / (stem + ext);
            conv.report = a.output / (stem + ".convert.json");
            conv.build = run.build;
            conv.flags = run.flags;
            conv.quiet = true;
            long kb = 0;
            status = runChild([&] { return runConvert(conv); }, run.threads, kb, log);
            if (status != 0) break;
            const json cr = readJsonFile(conv.report);
            for (const auto& c : kConvertColumns) cols[c.first].push_back(at(cr, c.second));
            cols["file_bytes"].push_back(double(std::filesystem::file_size(conv.output)));
            cols["convert_peak_kb"].push_back(double(kb));
            if (!render) continue;
            RenderArgs rend;
            rend.inputs = {a.input};
            rend.output = a.output / (stem + ".exr");
            rend.report = a.output / (stem + ".render.json");
            rend.build = run.build;
            rend.flags = run.flags;
            rend.normals = run.normals;
            rend.samples = run.samples;
            rend.quiet = true;
            status = runChild([&] { return runRender(rend); }, run.threads, kb, log);
            if (status != 0) break;
            const json rr = readJsonFile(rend.report);
            for (const auto& c : kRenderColumns) cols[c.first].push_back(at(rr, c.second));
            cols["render_peak_kb"].push_back(double(kb));
        }
        for (size_t i = 0; i < axes.size(); ++i) csv << axes[i].values[pick[i]] << ",";
        csv << status;
        auto put = [&](const std::string& name) {
            const double m = median(cols[name]);
            csv << ",";
            if (!std::isnan(m)) csv << m;
        };
        for (const auto& c : kConvertColumns) put(c.first);
        put("file_bytes");
        put("convert_peak_kb");
        if (render) {
            for (const auto& c : kRenderColumns) put(c.first);
            put("render_peak_kb");
        }
        csv << "\n" << std::flush;
        if (!a.quiet)
            std::cerr << "dmap sweep: setting " << s + 1 << "/" << settings << (status ? " failed (see sweep.log)" : "") << "\n";
    }
    csv.close();
    if (!a.plotScript.empty()) {
        const std::string cmd = "/usr/bin/python3 '" + a.plotScript.string() + "' '" + csvPath.string() + "' '" +
                                a.output.string() + "' >> '" + log.string() + "' 2>&1";
        if (std::system(cmd.c_str()) != 0 && !a.quiet)
            warn("the plots were not drawn (python3-matplotlib missing?); sweep.csv is complete. See " + log.string());
    }
    if (!a.quiet) std::cerr << "dmap sweep: " << settings << " setting(s) in " << csvPath.string() << "\n";
    return 0;
}

std::filesystem::path sweepPlotScript(const char* argv0) {
    std::error_code ec;
    const std::filesystem::path source = DMAP_SWEEP_PLOT;
    if (std::filesystem::is_regular_file(source, ec)) return source;
    const std::filesystem::path program(argv0);
    if (!program.has_parent_path()) return {}; // found on PATH: no folder to look beside
    const auto installed = program.parent_path() / "../share/dmap/sweep_plot.py";
    if (std::filesystem::is_regular_file(installed, ec)) return installed;
    return {};
}

} // namespace dmap::cli
