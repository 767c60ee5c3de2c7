#include "core/base/errors.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>

namespace dmap {

unsigned long long physicalMemoryBytes() {
    const long pages = sysconf(_SC_PHYS_PAGES);
    const long size = sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || size <= 0) return 0;
    return static_cast<unsigned long long>(pages) * static_cast<unsigned long long>(size);
}

std::string formatBytes(double bytes) {
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
    int u = 0;
    while (bytes >= 1024.0 && u < 6) {
        bytes /= 1024.0;
        ++u;
    }
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g %s", bytes, units[u]);
    return buf;
}

namespace {

/// Address space still free under the process's RLIMIT_AS (ulimit -v), or a
/// negative number if it has none: the limit less the size already mapped.
double addressSpaceLeft() {
    struct rlimit rl {};
    if (getrlimit(RLIMIT_AS, &rl) != 0 || rl.rlim_cur == RLIM_INFINITY) return -1.0;
    double mapped = 0.0;
    std::ifstream statm("/proc/self/statm"); // first field: total program size in pages
    unsigned long long pages = 0;
    if (statm >> pages) mapped = double(pages) * double(sysconf(_SC_PAGE_SIZE));
    return std::max(0.0, double(rl.rlim_cur) - mapped);
}

} // namespace

void checkMemoryBudget(double bytes, const std::string& what, const std::string& remedy) {
    double budget = 0.8 * static_cast<double>(physicalMemoryBytes());
    std::string limit = "this machine allows";
    if (const char* env = std::getenv("DMAP_MEMORY_LIMIT_MB")) {
        budget = std::atof(env) * 1048576.0;
        limit = "DMAP_MEMORY_LIMIT_MB allows";
    }
    if (const double left = addressSpaceLeft(); left >= 0 && 0.8 * left < budget) {
        budget = 0.8 * left;
        limit = "the process's address-space limit (ulimit -v) leaves";
    }
    if (budget <= 0 && limit == "this machine allows") return;
    if (!(bytes <= budget)) {
        throw ResourceError(what + " would need about " + formatBytes(bytes) + " of memory, more than the " + formatBytes(budget) +
                            " " + limit + "; " + remedy);
    }
}

} // namespace dmap
