#include "core/base/errors.h"

#include <cstdio>
#include <cstdlib>
#include <unistd.h>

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

void checkMemoryBudget(double bytes, const std::string& what, const std::string& remedy) {
    double budget = 0.8 * static_cast<double>(physicalMemoryBytes());
    if (const char* env = std::getenv("DMAP_MEMORY_LIMIT_MB")) budget = std::atof(env) * 1048576.0;
    if (budget <= 0) return;
    if (!(bytes <= budget)) {
        throw ResourceError(what + " would need about " + formatBytes(bytes) +
                            " of memory, more than the " + formatBytes(budget) +
                            " this machine allows; " + remedy);
    }
}

} // namespace dmap
