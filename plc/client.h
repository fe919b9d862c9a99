#pragma once

/// @file
/// The crane PC's side of the PLC link: a Modbus/TCP client with a fixed-rate cycle.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "common/realtime.h"
#include "plc/registers.h"
#include "plc/tls.h"

namespace cranepick::plc {

using SteadyClock = std::chrono::steady_clock;

struct ClientOptions {
  std::string host = "127.0.0.1";
  std::uint16_t port = 5020;
  /// Modbus/TCP Security (plc/tls.h; usually on port 802): set, the link is TLS with mutual
  /// certificates and a failed handshake is a lost link like a refused connect. Empty: plain.
  TlsSettings tls;
  std::uint8_t unit_id = 1;
  double rate_hz = 100.0;  ///< cycle rate, 1 to 1000 Hz
  std::chrono::milliseconds connect_timeout{500};
  /// One transaction's deadline; a miss drops the link (and reconnects). 0: one cycle period,
  /// at least 5 ms.
  std::chrono::milliseconds transaction_timeout{0};
  std::chrono::milliseconds reconnect_min{50};    ///< back-off doubles from here...
  std::chrono::milliseconds reconnect_max{1000};  ///< ...up to here
  /// SCHED_FIFO priority of the cycle thread (1..99), 0 for ordinary scheduling; see realtime().
  int realtime_priority = 0;
  /// Joint limits (joint units) of each axis: setpoints outside are refused before sending.
  AxisValues min{};
  AxisValues max{};
};

/// The lifecycle, as ros2_control's hardware interfaces: configure connects and starts the
/// cycle with the PLC disabled, activate enables motion, deactivate stops and holds.
enum class LinkState {
  kUnconfigured,  ///< not started, or shut down
  kInactive,      ///< cycling, PLC not enabled: setpoints follow the measurement (hold)
  kActive,        ///< cycling, PLC enabled, setpoints are the target
  kLinkLost,      ///< connection down; reconnecting with back-off
};
std::string_view LinkStateName(LinkState state);

struct FeedbackSample {
  Feedback feedback;
  SteadyClock::time_point received;
  std::uint64_t cycle = 0;
  std::chrono::nanoseconds age() const { return SteadyClock::now() - received; }
};

enum class WaitResult { kInPosition, kTimeout, kFault, kLinkLost, kNotActive };

struct WaitOutcome {
  WaitResult result = WaitResult::kTimeout;
  std::string reason;  ///< empty when in position
  bool ok() const { return result == WaitResult::kInPosition; }
};

struct ClientStats {
  std::uint64_t cycles = 0;      ///< completed transactions
  std::uint64_t missed = 0;      ///< ticks skipped because a transaction was still running
  std::uint64_t timeouts = 0;    ///< transactions past their deadline
  std::uint64_t exceptions = 0;  ///< exception responses
  std::uint64_t reconnects = 0;  ///< successful connects after the first
};

/// Runs the PLC cycle on its own thread: every period one function-23 transaction writes the
/// command (control word, heartbeat, six setpoints) and reads the feedback block. Every
/// transaction has a deadline; a miss or a socket error makes the link lost, pending waits fail,
/// and the client reconnects with exponential back-off. After a reconnect it reads the crane's
/// position first and resumes holding there (no jump); if it was active it re-enables.
/// Thread-safe.
class Client final {
 public:
  /// Throws std::invalid_argument for a bad rate, std::runtime_error naming a TLS file that
  /// cannot be used.
  explicit Client(ClientOptions options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// Connects and starts the cycle (inactive). Returns an empty string on success, else why not
  /// (the client is then shut down). Call once per Client; make a new one to start over.
  std::string Configure(std::chrono::milliseconds timeout = std::chrono::seconds(2));
  /// Clears latched PLC faults (reset pulse), sets the target to the measured position and
  /// enables the PLC; waits until the PLC reports enabled. Returns an empty string on success,
  /// else why the PLC did not enable (a fault it still reports, the link). Throws
  /// std::logic_error when not configured.
  std::string Activate(std::chrono::milliseconds timeout = std::chrono::milliseconds(500));
  /// Stop and hold: the PLC closes its valves and freezes its reference.
  void Deactivate();
  /// Stops the cycle and closes the connection (after a last stop command when it can).
  void Shutdown();

  /// Sets the target configuration (joint units). Throws std::invalid_argument naming the axis
  /// when a value is not finite or outside the joint limits: nothing is sent.
  void SetTarget(const AxisValues& target);
  AxisValues target() const;

  std::optional<FeedbackSample> LatestFeedback() const;
  LinkState state() const;
  ClientStats stats() const;
  /// What came of options.realtime_priority for the cycle thread (set once Configure() ran).
  RealtimeResult realtime() const;

  /// Waits until every axis is within `tolerance` of the target and stays there for `dwell`;
  /// fails at once on a PLC fault (reason names it), a lost link, or deactivation.
  WaitOutcome WaitInPosition(const AxisValues& tolerance, std::chrono::milliseconds dwell,
                             std::chrono::milliseconds timeout) const;

  /// Called on the client's thread after every completed transaction with its round-trip time
  /// (the benchmark's probe). Set before Configure().
  void SetTransactionObserver(std::function<void(std::chrono::nanoseconds)> observer);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cranepick::plc
