#pragma once

/// @file
/// The emulated PLC on the network: a Modbus/TCP server on Boost.Asio over a PlcCore, and the
/// real-time scan runner that steps it.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "plc/emulator/plc_core.h"
#include "plc/tls.h"

namespace cranepick::plc {

/// Serves PlcCore's registers over Modbus/TCP: one writer (the write lease, plc/REGISTERS.md)
/// and any number of read-only monitors. A connection whose stream is not Modbus/TCP is closed.
/// Runs its io_context on its own thread from Start() until Stop() or destruction.
class EmulatorServer final {
 public:
  /// Binds to `address`:`port` (port 0 picks a free one); with `tls` set, serves Modbus/TCP
  /// Security only (plc/tls.h): a client must complete a TLS handshake with a certificate of
  /// tls.ca_file within 5 s before any request is read. Throws std::runtime_error naming the
  /// address when it cannot bind, or the TLS file that cannot be used.
  EmulatorServer(PlcCore& core, const std::string& address, std::uint16_t port,
                 const TlsSettings& tls = {});
  ~EmulatorServer();
  EmulatorServer(const EmulatorServer&) = delete;
  EmulatorServer& operator=(const EmulatorServer&) = delete;

  void Start();
  /// Closes the listening socket and every connection, and joins the thread.
  void Stop();
  std::uint16_t port() const;
  int connections() const { return connections_.load(); }
  bool tls() const;
  /// TLS clients refused so far (failed or timed-out handshakes).
  int refused_handshakes() const;
  /// Called on the server's thread with one line per TLS client accepted or refused. Set
  /// before Start().
  void SetLog(std::function<void(const std::string&)> log);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<int> connections_{0};
};

/// Steps a PlcCore at its scan period in real time divided by `speed` (speed 2: twice as fast as
/// real time), on its own thread. A scan that starts late is counted as an overrun; simulated
/// time still advances by exactly one scan period per step.
class ScanRunner final {
 public:
  ScanRunner(PlcCore& core, double speed = 1.0);
  ~ScanRunner();
  ScanRunner(const ScanRunner&) = delete;
  ScanRunner& operator=(const ScanRunner&) = delete;

  void Start();
  void Stop();
  std::uint64_t scans() const { return scans_.load(); }
  std::uint64_t overruns() const { return overruns_.load(); }

 private:
  PlcCore& core_;
  double speed_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> scans_{0};
  std::atomic<std::uint64_t> overruns_{0};
  std::thread thread_;
};

}  // namespace cranepick::plc
