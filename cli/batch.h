// batch.h: the jobs of a batch command: output name patterns, the list of
// (input, frame) jobs, and shards of it for job arrays (Slurm).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace dmap::cli {

/// An output file name with fields: {name} (the input's file name without its
/// extension), {frame} (the frame number), {frame:0Nd} (zero-padded to N
/// digits, N = 1..9); {{ and }} are literal braces. Anything else in braces is
/// an error.
class OutputPattern {
public:
    OutputPattern() = default;
    /// Throws UserError naming `flag` for an unknown field or an unbalanced brace.
    OutputPattern(const std::string& text, const std::string& flag);
    std::filesystem::path expand(const std::string& name, int frame) const;
    bool hasName() const { return mHasName; }
    bool hasFrame() const { return mHasFrame; }
    const std::string& text() const { return mText; }

private:
    struct Piece {
        std::string literal; ///< literal text, or empty for a field
        enum { Literal, Name, Frame } kind = Literal;
        int width = 0;       ///< zero-padded width of {frame:0Nd}, 0: as is
    };
    std::string mText;
    std::vector<Piece> mPieces;
    bool mHasName = false, mHasFrame = false;
};

/// {name} of an input: its file name without its extension (and without .gz).
std::string inputName(const std::filesystem::path& p);

/// One output of a batch: input number `input` at `frame`.
struct Job {
    size_t input = 0;
    int frame = 0;
    std::filesystem::path output;
    std::filesystem::path png; ///< empty: no preview
};

/// Which part of the job list this process renders: jobs k with k % count ==
/// index, so every job is in exactly one shard whatever the count.
struct Shard {
    int index = 0;
    int count = 1;
};

/// "I/N" (0 <= I < N) or "slurm": SLURM_ARRAY_TASK_ID less SLURM_ARRAY_TASK_MIN,
/// of SLURM_ARRAY_TASK_COUNT tasks (or MAX - MIN + 1). Throws UserError.
Shard parseShard(const std::string& text);

/// The jobs of `shard`, in order, out of every (input, frame) pair.
std::vector<Job> shardJobs(const std::vector<Job>& all, const Shard& shard);

/// "1-240", "1-240:2" or "7": a frame range. Throws UserError naming --frames.
struct FrameSpec {
    int start = 1, end = 1, step = 1;
};
FrameSpec parseFrames(const std::string& text);

/// Throws UserError if two jobs would write one file, naming both and what the
/// pattern misses ({frame}, {name}).
void checkDistinctOutputs(const std::vector<Job>& jobs, const std::vector<std::string>& inputNames,
                          const OutputPattern& pattern, const std::string& flag);

} // namespace dmap::cli
