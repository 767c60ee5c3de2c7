// errors.h: the typed exceptions dmap's libraries throw. The libraries never exit;
// cli/main maps UserError (bad input, refused request) to exit status 1 and
// everything else to 2.
#pragma once

#include <stdexcept>
#include <string>

namespace dmap {

/// Bad input or a request that cannot be met. The message names the input, the
/// problem and what would be valid.
struct UserError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// A request refused because it would exhaust memory; the message carries the estimate.
struct ResourceError : UserError {
    using UserError::UserError;
};

/// Bytes of physical memory on this machine (0 if unknown).
unsigned long long physicalMemoryBytes();

/// Throws ResourceError if `bytes` exceeds the memory budget (80 % of physical
/// memory, or DMAP_MEMORY_LIMIT_MB when set). `what` describes the request and
/// `remedy` what would fit.
void checkMemoryBudget(double bytes, const std::string& what,
                       const std::string& remedy = "use a larger voxel size or a smaller half-width");

/// "1.5 GiB" style formatting for messages.
std::string formatBytes(double bytes);

} // namespace dmap
