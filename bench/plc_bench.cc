// plc-bench: the PLC link's cycle on loopback. cranepick's client runs its fixed-rate cycle
// against the emulated PLC; then a libmodbus client does the same function-23 transaction at the
// same rate against the same emulator. Before them, in each round, the machine alone: a bare
// sleep loop at the same rate and a loop that never sleeps, which bound what any client can do
// on this machine. With --tls, cranepick's client runs a third phase each round over Modbus/TCP
// Security (TLS, certificates from cranepick-pki) against the same emulated PLC. Prints figures;
// never passes or fails on time.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <modbus/modbus.h>

#include "bench/pki_site.h"
#include "common/temp_dir.h"
#include "plc/client.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "sim/cell/crane_plc.h"

namespace {

using namespace cranepick::plc;  // NOLINT(google-build-using-namespace)
using Clock = std::chrono::steady_clock;

Clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(std::lround(p * static_cast<double>(values.size() - 1)))];
}

/// cranepick's client: RTT of every transaction in µs, and the ticks it missed.
std::vector<double> RunClient(const PlcConfig& config, std::uint16_t port, double rate,
                              double seconds, ClientStats& stats, const TlsSettings& tls = {}) {
  ClientOptions options;
  options.port = port;
  options.tls = tls;
  options.rate_hz = rate;
  for (int i = 0; i < kNumAxes; ++i) {
    options.min[i] = config.axes[i].min;
    options.max[i] = config.axes[i].max;
  }
  std::mutex mutex;
  std::vector<double> rtt_us;
  rtt_us.reserve(static_cast<std::size_t>(rate * seconds * 1.2) + 16);
  Client client(options);
  client.SetTransactionObserver([&](std::chrono::nanoseconds rtt) {
    const std::lock_guard lock(mutex);
    rtt_us.push_back(std::chrono::duration<double, std::micro>(rtt).count());
  });
  if (const std::string error = client.Configure(); !error.empty()) throw std::runtime_error(error);
  if (const std::string error = client.Activate(); !error.empty()) throw std::runtime_error(error);
  {
    const std::lock_guard lock(mutex);
    rtt_us.clear();
  }
  const ClientStats before = client.stats();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  const ClientStats after = client.stats();
  client.Shutdown();
  stats.cycles = after.cycles - before.cycles;
  stats.missed = after.missed - before.missed;
  stats.timeouts = after.timeouts - before.timeouts;
  const std::lock_guard lock(mutex);
  return rtt_us;
}

/// A libmodbus client doing the same transaction at the same rate.
std::vector<double> RunLibmodbus(const PlcCore& core, std::uint16_t port, double rate,
                                 double seconds) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  if (ctx == nullptr || modbus_connect(ctx) != 0) {
    throw std::runtime_error(std::string("libmodbus cannot connect: ") + modbus_strerror(errno));
  }
  modbus_set_slave(ctx, 1);
  const Command hold = core.command();
  Command command = hold;
  command.control = control::kEnable;
  std::vector<std::uint16_t> feedback(reg::kFeedbackCount);
  std::vector<double> rtt_us;
  const auto period = Seconds(1.0 / rate);
  const auto end = Clock::now() + Seconds(seconds);
  auto next = Clock::now();
  while (next < end) {
    ++command.heartbeat;
    const CommandRegisters registers = EncodeCommand(command);
    const auto t0 = Clock::now();
    const int rc =
        modbus_write_and_read_registers(ctx, reg::kControl, reg::kCommandCount, registers.data(),
                                        reg::kFeedbackMirror, reg::kFeedbackCount, feedback.data());
    const auto t1 = Clock::now();
    if (rc == reg::kFeedbackCount)
      rtt_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    next += period;
    std::this_thread::sleep_until(next);
  }
  modbus_close(ctx);
  modbus_free(ctx);
  return rtt_us;
}

/// What the machine itself allows at this rate, with no I/O: ticks of a bare absolute-time sleep
/// loop that woke more than a period late (the client's own criterion for a missed tick).
struct TimerAlone {
  std::uint64_t ticks = 0;
  std::uint64_t late = 0;
  double max_late_us = 0.0;
};

void RunTimerAlone(double rate, double seconds, TimerAlone& result) {
  const auto period = Seconds(1.0 / rate);
  const auto end = Clock::now() + Seconds(seconds);
  auto next = Clock::now() + period;
  while (next < end) {
    std::this_thread::sleep_until(next);
    const auto lateness = Clock::now() - next;
    ++result.ticks;
    if (lateness > period) ++result.late;
    result.max_late_us =
        std::max(result.max_late_us, std::chrono::duration<double, std::micro>(lateness).count());
    next += period;
    while (next + period < Clock::now()) next += period;  // skipped, as the client skips them
  }
}

/// A thread that never sleeps: the longest gaps between two readings of the clock are the times
/// the virtual CPU was taken away from it.
struct BusyAlone {
  std::uint64_t gaps_over_period = 0;
  double max_gap_us = 0.0;
};

void RunBusyAlone(double rate, double seconds, BusyAlone& result) {
  const auto period = Seconds(1.0 / rate);
  const auto end = Clock::now() + Seconds(seconds);
  auto previous = Clock::now();
  while (previous < end) {
    const auto now = Clock::now();
    const auto gap = now - previous;
    if (gap > period) ++result.gaps_over_period;
    result.max_gap_us =
        std::max(result.max_gap_us, std::chrono::duration<double, std::micro>(gap).count());
    previous = now;
  }
}

/// Certificates for the TLS phase: a throwaway cranepick-pki site in `dir`.
void MakeCertificates(const std::filesystem::path& dir) {
  const std::string site = (dir / "site").string();
  cranepick::RunPki({{"init", site, "--site", "plc-bench"},
                     {"tls", site, "plc", "server", "--ip", "127.0.0.1"},
                     {"tls", site, "cranepc", "client"}},
                    dir / "pki.log");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the PLC link's cycle on loopback against libmodbus."};
  std::string config_file = "deploy/config/crane.yaml";
  double seconds = 5.0;
  double rate = 1000.0;
  app.add_option("--config", config_file, "crane model YAML")->check(CLI::ExistingFile);
  app.add_option("--seconds", seconds, "duration of each phase")->check(CLI::PositiveNumber);
  app.add_option("--rate", rate, "cycle rate, Hz (1 to 1000)")->check(CLI::Range(1.0, 1000.0));
  bool tls = false;
  app.add_flag("--tls", tls, "also time the client over Modbus/TCP Security (TLS)");
  CLI11_PARSE(app, argc, argv);
  try {
    const PlcConfig config = cranepick::sim::LoadCranePlcConfig(config_file);
    PlcCore core(config, {0.0, 0.35, -1.05, 0.1, 0.0, 0.1});
    EmulatorServer server(core, "127.0.0.1", 0);
    const cranepick::TempDir scratch("plc-bench");
    std::unique_ptr<EmulatorServer> tls_server;
    if (tls) {
      MakeCertificates(scratch.path());
      tls_server = std::make_unique<EmulatorServer>(core, "127.0.0.1", 0,
                                                    TlsFolder(scratch / "site/tls/plc"));
    }
    ScanRunner runner(core);
    runner.Start();
    server.Start();
    if (tls_server) tls_server->Start();
    // The two clients take turns in half-second rounds, so that both see the same load from
    // whatever else runs on the machine.
    const int rounds = std::max(1, static_cast<int>(std::lround(seconds / 0.5)));
    const double round_seconds = seconds / rounds;
    ClientStats stats;
    ClientStats tls_stats;
    std::vector<double> over_tls;
    std::vector<double> ours;
    std::vector<double> theirs;
    TimerAlone timer;
    BusyAlone busy;
    for (int round = 0; round < rounds; ++round) {
      // The machine alone, under the same load (the emulator scanning) but with no link: a bare
      // sleep loop at the rate, then a loop that never sleeps, a tenth of the round each.
      RunTimerAlone(rate, round_seconds, timer);
      RunBusyAlone(rate, round_seconds / 10.0, busy);
      ClientStats round_stats;
      const std::vector<double> a =
          RunClient(config, server.port(), rate, round_seconds, round_stats);
      ours.insert(ours.end(), a.begin(), a.end());
      stats.cycles += round_stats.cycles;
      stats.missed += round_stats.missed;
      stats.timeouts += round_stats.timeouts;
      // The emulator frees the write lease when the client disconnects.
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      const std::vector<double> b = RunLibmodbus(core, server.port(), rate, round_seconds);
      theirs.insert(theirs.end(), b.begin(), b.end());
      if (tls_server) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        ClientStats s;
        const std::vector<double> c = RunClient(config, tls_server->port(), rate, round_seconds, s,
                                                TlsFolder(scratch / "site/tls/cranepc"));
        over_tls.insert(over_tls.end(), c.begin(), c.end());
        tls_stats.cycles += s.cycles;
        tls_stats.missed += s.missed;
        tls_stats.timeouts += s.timeouts;
      }
    }
    if (tls_server) tls_server->Stop();
    server.Stop();
    runner.Stop();
    std::printf("plc-bench: emulator scans=%llu overruns=%llu client timeouts=%llu\n",
                static_cast<unsigned long long>(runner.scans()),
                static_cast<unsigned long long>(runner.overruns()),
                static_cast<unsigned long long>(stats.timeouts));
    std::printf(
        "plc-bench: machine alone: sleep_ticks=%llu sleep_late_over_period=%llu "
        "sleep_max_late_us=%.0f busy_seconds=%.2f busy_gaps_over_period=%llu "
        "busy_max_gap_us=%.0f\n",
        static_cast<unsigned long long>(timer.ticks), static_cast<unsigned long long>(timer.late),
        timer.max_late_us, seconds / 10.0, static_cast<unsigned long long>(busy.gaps_over_period),
        busy.max_gap_us);
    std::printf(
        "plc-bench: rate_hz=%.0f cycles=%llu missed=%llu rtt_p50_us=%.1f rtt_p99_us=%.1f "
        "libmodbus_rtt_p50_us=%.1f libmodbus_rtt_p99_us=%.1f\n",
        rate, static_cast<unsigned long long>(stats.cycles),
        static_cast<unsigned long long>(stats.missed), Percentile(ours, 0.5),
        Percentile(ours, 0.99), Percentile(theirs, 0.5), Percentile(theirs, 0.99));
    if (tls_server) {
      std::printf(
          "plc-bench: tls rate_hz=%.0f cycles=%llu missed=%llu timeouts=%llu rtt_p50_us=%.1f "
          "rtt_p99_us=%.1f (Modbus/TCP Security, same rounds)\n",
          rate, static_cast<unsigned long long>(tls_stats.cycles),
          static_cast<unsigned long long>(tls_stats.missed),
          static_cast<unsigned long long>(tls_stats.timeouts), Percentile(over_tls, 0.5),
          Percentile(over_tls, 0.99));
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plc-bench: %s\n", e.what());
    return 2;
  }
}
