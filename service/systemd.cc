#include "service/systemd.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <mutex>

#include <sys/stat.h>
#include <systemd/sd-daemon.h>

namespace cranepick::service {

namespace {

std::mutex log_mutex;
std::string log_program = "graspd";  // guarded by log_mutex

/// Whether stderr is the journal stream systemd set up ("<device>:<inode>" in JOURNAL_STREAM).
bool StderrIsJournal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  unsigned long long device = 0;
  unsigned long long inode = 0;
  if (std::sscanf(stream, "%llu:%llu", &device, &inode) != 2) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == device &&
         static_cast<unsigned long long>(st.st_ino) == inode;
}

}  // namespace

void SetLogProgram(std::string name) {
  const std::lock_guard lock(log_mutex);
  log_program = std::move(name);
}

void Log(LogPriority priority, std::string_view text) {
  static const bool journal = StderrIsJournal();
  const std::lock_guard lock(log_mutex);
  const auto length = static_cast<int>(text.size());
  if (journal) {
    std::fprintf(stderr, "<%d>%.*s\n", static_cast<int>(priority), length, text.data());
  } else {
    const char* level = priority == LogPriority::kError     ? "error: "
                        : priority == LogPriority::kWarning ? "warning: "
                                                            : "";
    std::fprintf(stderr, "%s: %s%.*s\n", log_program.c_str(), level, length, text.data());
  }
  std::fflush(stderr);
}

bool Notify(const std::string& state) { return sd_notify(0, state.c_str()) > 0; }

std::optional<std::chrono::microseconds> WatchdogPingInterval() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) <= 0 || usec == 0) return std::nullopt;
  return std::chrono::microseconds(static_cast<std::int64_t>(usec / 2));
}

}  // namespace cranepick::service
