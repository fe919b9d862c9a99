#pragma once

/// @file
/// What graspd tells systemd: readiness, watchdog pings and stopping through sd_notify
/// (Type=notify units; a no-op without NOTIFY_SOCKET), and log lines with journald priorities.

#include <chrono>
#include <optional>
#include <string>
#include <string_view>

namespace cranepick::service {

/// syslog priorities, as journald reads them from a `<N>` line prefix.
enum class LogPriority { kError = 3, kWarning = 4, kNotice = 5, kInfo = 6, kDebug = 7 };

/// Writes one line to stderr, thread-safe. When stderr is the journal (systemd's JOURNAL_STREAM
/// names it), the line starts with `<N>` so that journald files it under its priority; otherwise
/// it reads "<program>: <level>: <text>" (the level only for warnings and errors).
void Log(LogPriority priority, std::string_view text);
/// The program name Log() writes (default "graspd").
void SetLogProgram(std::string name);

/// sd_notify(3): `state` such as "READY=1" or "STATUS=..."; false when not under systemd.
bool Notify(const std::string& state);

/// Half the watchdog interval systemd asked for (WATCHDOG_USEC, for this PID), or nullopt when
/// there is no watchdog.
std::optional<std::chrono::microseconds> WatchdogPingInterval();

}  // namespace cranepick::service
