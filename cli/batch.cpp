#include "cli/batch.h"

#include "core/base/errors.h"

#include <cstdlib>
#include <map>

namespace dmap::cli {
namespace {

/// A non-negative decimal integer that fits an int, or nullopt.
std::optional<long long> integer(const std::string& s) {
    if (s.empty() || s.size() > 10) return std::nullopt;
    long long v = 0;
    for (char c : s) {
        if (c < '0' || c > '9') return std::nullopt;
        v = v * 10 + (c - '0');
    }
    if (v > 2147483647LL) return std::nullopt;
    return v;
}

/// A possibly negative integer (frame numbers may be negative).
std::optional<long long> signedInteger(const std::string& s) {
    if (!s.empty() && s[0] == '-') {
        const auto v = integer(s.substr(1));
        return v ? std::optional<long long>(-*v) : std::nullopt;
    }
    return integer(s);
}

} // namespace

OutputPattern::OutputPattern(const std::string& text, const std::string& flag) : mText(text) {
    auto bad = [&](const std::string& why) {
        throw UserError(flag + " \"" + text + "\": " + why +
                        "; fields are {name}, {frame} and {frame:0Nd} (N = 1..9), {{ and }} are literal braces");
    };
    std::string lit;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (c == '}') {
            if (i + 1 < text.size() && text[i + 1] == '}') {
                lit += '}';
                ++i;
                continue;
            }
            bad("a '}' without its '{'");
        }
        if (c != '{') {
            lit += c;
            continue;
        }
        if (i + 1 < text.size() && text[i + 1] == '{') {
            lit += '{';
            ++i;
            continue;
        }
        const size_t close = text.find('}', i);
        if (close == std::string::npos) bad("a '{' without its '}'");
        const std::string field = text.substr(i + 1, close - i - 1);
        if (!lit.empty()) mPieces.push_back({lit});
        lit.clear();
        Piece p;
        if (field == "name") {
            p.kind = Piece::Name;
            mHasName = true;
        } else if (field == "frame") {
            p.kind = Piece::Frame;
            mHasFrame = true;
        } else if (field.size() == 9 && field.compare(0, 7, "frame:0") == 0 && field[7] >= '1' && field[7] <= '9' &&
                   field[8] == 'd') {
            p.kind = Piece::Frame;
            p.width = field[7] - '0';
            mHasFrame = true;
        } else {
            bad("unknown field {" + field + "}");
        }
        mPieces.push_back(p);
        i = close;
    }
    if (!lit.empty()) mPieces.push_back({lit});
}

std::filesystem::path OutputPattern::expand(const std::string& name, int frame) const {
    std::string out;
    for (const Piece& p : mPieces) {
        if (p.kind == Piece::Literal) out += p.literal;
        else if (p.kind == Piece::Name) out += name;
        else {
            std::string digits = std::to_string(frame < 0 ? -(long long)frame : (long long)frame);
            if (int(digits.size()) < p.width) digits.insert(0, size_t(p.width) - digits.size(), '0');
            out += (frame < 0 ? "-" : "") + digits;
        }
    }
    return out;
}

Shard parseShard(const std::string& text) {
    Shard s;
    if (text == "slurm") {
        auto env = [](const char* name) -> std::optional<long long> {
            const char* v = std::getenv(name);
            return v ? integer(v) : std::nullopt;
        };
        const auto id = env("SLURM_ARRAY_TASK_ID");
        if (!id)
            throw UserError("--shard slurm: SLURM_ARRAY_TASK_ID is not set to a number; run inside a Slurm job array "
                            "(sbatch --array=0-N), or give --shard I/N");
        const auto lo = env("SLURM_ARRAY_TASK_MIN"), hi = env("SLURM_ARRAY_TASK_MAX"), n = env("SLURM_ARRAY_TASK_COUNT");
        const auto st = env("SLURM_ARRAY_TASK_STEP");
        const long long min = lo ? *lo : 0, step = st && *st > 0 ? *st : 1;
        // A range with a step (--array=0-9:2): task ids min, min + step, ..., max.
        const long long spanned = hi ? (*hi - min) / step + 1 : 0;
        const long long count = n ? *n : spanned;
        if (hi && n && *n != spanned)
            throw UserError("--shard slurm: the array's " + std::to_string(*n) + " tasks are not the range " +
                            std::to_string(min) + "-" + std::to_string(*hi) + (step > 1 ? ":" + std::to_string(step) : "") +
                            " (a list such as --array=1,3,7?); submit a range (sbatch --array=0-N[:STEP]) or give --shard I/N");
        if (count < 1 || *id < min || (*id - min) % step != 0 || (*id - min) / step >= count)
            throw UserError("--shard slurm: task " + std::to_string(*id) + " is outside the array (SLURM_ARRAY_TASK_MIN " +
                            std::to_string(min) + ", step " + std::to_string(step) + ", " + std::to_string(count) +
                            " tasks); set SLURM_ARRAY_TASK_MIN with _MAX or _COUNT");
        s.index = int((*id - min) / step);
        s.count = int(count);
        return s;
    }
    const size_t slash = text.find('/');
    const auto i = slash == std::string::npos ? std::nullopt : integer(text.substr(0, slash));
    const auto n = slash == std::string::npos ? std::nullopt : integer(text.substr(slash + 1));
    if (!i || !n || *n < 1)
        throw UserError("--shard \"" + text + "\" must be I/N with 0 <= I < N (e.g. 0/4), or slurm");
    if (*i >= *n)
        throw UserError("--shard \"" + text + "\": index " + std::to_string(*i) + " is out of range; valid: 0 to " +
                        std::to_string(*n - 1));
    s.index = int(*i);
    s.count = int(*n);
    return s;
}

std::vector<Job> shardJobs(const std::vector<Job>& all, const Shard& shard) {
    std::vector<Job> out;
    for (size_t k = 0; k < all.size(); ++k)
        if (int(k % size_t(shard.count)) == shard.index) out.push_back(all[k]);
    return out;
}

FrameSpec parseFrames(const std::string& text) {
    auto bad = [&](const std::string& why) {
        throw UserError("--frames \"" + text + "\": " + why + "; valid: F, A-B or A-B:S with A <= B and S >= 1 (e.g. 1-240:2)");
    };
    FrameSpec f;
    std::string range = text;
    const size_t colon = text.find(':');
    if (colon != std::string::npos) {
        const auto step = integer(text.substr(colon + 1));
        if (!step || *step < 1) bad("the step must be an integer >= 1");
        f.step = int(*step);
        range = text.substr(0, colon);
    }
    // The dash between A and B (not a leading minus sign).
    const size_t dash = range.find('-', 1);
    const auto a = signedInteger(dash == std::string::npos ? range : range.substr(0, dash));
    const auto b = dash == std::string::npos ? a : signedInteger(range.substr(dash + 1));
    if (!a || !b) bad("not a frame range");
    if (*b < *a) bad("the range is reversed (end " + std::to_string(*b) + " before start " + std::to_string(*a) + ")");
    f.start = int(*a);
    f.end = int(*b);
    return f;
}

std::string inputName(const std::filesystem::path& p) {
    std::filesystem::path f = p.filename();
    if (f.extension() == ".gz" || f.extension() == ".GZ") f = f.stem();
    return f.stem().string();
}

void checkDistinctOutputs(const std::vector<Job>& jobs, const std::vector<std::string>& inputNames,
                          const OutputPattern& pattern, const std::string& flag) {
    std::map<std::filesystem::path, const Job*> seen;
    for (const Job& j : jobs) {
        for (const auto& path : {j.output, j.png}) {
            if (path.empty()) continue;
            const auto [it, fresh] = seen.emplace(path.lexically_normal(), &j);
            if (fresh) continue;
            const Job& o = *it->second;
            std::string hint;
            if (o.frame != j.frame && !pattern.hasFrame()) hint = "; add {frame} to the pattern";
            else if (o.input != j.input && !pattern.hasName()) hint = "; add {name} to the pattern";
            else if (o.input != j.input) hint = "; the inputs have the same {name}: rename one or put them in separate runs";
            throw UserError(flag + " \"" + pattern.text() + "\" gives two outputs one name, " + path.string() + ": " +
                            inputNames[o.input] + " frame " + std::to_string(o.frame) + " and " + inputNames[j.input] +
                            " frame " + std::to_string(j.frame) + hint);
        }
    }
}

} // namespace dmap::cli
