// dmap sweep: convert (and render) over the product of knob values, each run a
// child process of this program measured as its report measures it, the median
// of --repeat runs kept; one CSV row per setting, then the plots (sweep_plot.py).
#include "cli/commands.h"

#include "core/base/errors.h"

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

namespace dmap::cli {
namespace {

using json = nlohmann::json;

/// A knob: its flag for convert / render, and whether render needs it.
struct Knob {
    const char* name;
    const char* flag;
    bool convert, render;
};
constexpr Knob kKnobs[] = {
    {"voxel-size", "--voxel-size", true, true}, {"resolution", "--resolution", true, true},
    {"encoding", "--encoding", true, true},     {"half-width", "--half-width", true, true},
    {"method", "--method", true, true},         {"normals", "--normals", false, true},
    {"samples", "--samples", false, true},      {"threads", "--threads", true, true},
};

const Knob& knob(const std::string& name) {
    for (const Knob& k : kKnobs)
        if (name == k.name) return k;
    std::string valid;
    for (const Knob& k : kKnobs) valid += (valid.empty() ? "" : ", ") + std::string(k.name);
    throw UserError("--vary " + name + ": unknown knob; valid: " + valid);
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
        for (const auto& x : a.values)
            if (x.empty()) throw UserError("--vary \"" + v + "\": an empty value");
        for (const Axis& b : axes)
            if (b.knob == a.knob) throw UserError("--vary " + a.knob + " is given twice");
        axes.push_back(a);
    }
    if (axes.empty()) throw UserError("sweep needs at least one --vary KNOB=V1,V2,...");
    return axes;
}

/// Runs this program with `args`; its exit status and peak memory (KiB).
int runSelf(const std::vector<std::string>& args, long& maxRssKb, const std::filesystem::path& log) {
    const pid_t pid = fork();
    if (pid < 0) throw std::runtime_error("sweep: fork failed");
    if (pid == 0) {
        std::vector<char*> argv;
        static const std::string self = "/proc/self/exe";
        argv.push_back(const_cast<char*>("dmap"));
        for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        if (!std::freopen(log.c_str(), "a", stderr) || !std::freopen("/dev/null", "w", stdout)) _exit(126);
        execv(self.c_str(), argv.data());
        _exit(127);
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

/// The flags of one setting for convert (render: also its knobs).
std::vector<std::string> flagsOf(const std::vector<Axis>& axes, const std::vector<size_t>& pick, bool render,
                                 std::string& threads) {
    std::vector<std::string> f;
    for (size_t i = 0; i < axes.size(); ++i) {
        const Knob& k = knob(axes[i].knob);
        const std::string& v = axes[i].values[pick[i]];
        if (std::string(k.name) == "threads") {
            threads = v;
            continue;
        }
        if (render ? k.render : k.convert) {
            f.push_back(k.flag);
            f.push_back(v);
        }
    }
    return f;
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
            std::string threads;
            std::vector<std::string> conv = flagsOf(axes, pick, false, threads);
            const std::filesystem::path grid = a.output / ("run" + std::to_string(s) + ext);
            const std::filesystem::path crep = a.output / ("run" + std::to_string(s) + ".convert.json");
            std::vector<std::string> args;
            if (!threads.empty()) args = {"--threads", threads};
            args.insert(args.end(), {"convert", a.input.string(), "-o", grid.string(), "--report", crep.string(), "--quiet"});
            args.insert(args.end(), conv.begin(), conv.end());
            long kb = 0;
            status = runSelf(args, kb, log);
            if (status != 0) break;
            const json cr = readJsonFile(crep);
            for (const auto& c : kConvertColumns) cols[c.first].push_back(at(cr, c.second));
            cols["file_bytes"].push_back(double(std::filesystem::file_size(grid)));
            cols["convert_peak_kb"].push_back(double(kb));
            if (!render) continue;
            std::vector<std::string> rend = flagsOf(axes, pick, true, threads);
            const std::filesystem::path rrep = a.output / ("run" + std::to_string(s) + ".render.json");
            args.clear();
            if (!threads.empty()) args = {"--threads", threads};
            args.insert(args.end(), {"render", a.input.string(), "-o", (a.output / ("run" + std::to_string(s) + ".exr")).string(),
                                     "--report", rrep.string(), "--quiet"});
            args.insert(args.end(), rend.begin(), rend.end());
            status = runSelf(args, kb, log);
            if (status != 0) break;
            const json rr = readJsonFile(rrep);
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
    const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    const auto installed = (ec ? std::filesystem::path(argv0) : exe).parent_path() / "../share/dmap/sweep_plot.py";
    if (std::filesystem::is_regular_file(installed, ec)) return installed;
    return {};
}

} // namespace dmap::cli
