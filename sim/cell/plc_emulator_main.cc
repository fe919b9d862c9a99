// plc-emulator: the crane's PLC and hydraulics, emulated, serving Modbus/TCP (plc/REGISTERS.md).

#include <chrono>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/angles.h"
#include "common/install_paths.h"
#include "common/signals.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "sim/cell/crane_plc.h"

int main(int argc, char** argv) {
  // Before the scan and server threads start, so that only this thread takes SIGINT and SIGTERM.
  const sigset_t signals = cranepick::BlockTerminationSignals();
  CLI::App app{"Emulated crane PLC: hydraulic axes, P-loops with linear interpolation, watchdog."};
  std::string config = cranepick::DefaultConfig("crane.yaml");
  std::string listen = "127.0.0.1";
  std::uint16_t port = 5020;
  double speed = 1.0;
  std::vector<double> initial = {0, 20, -60, 0, 0, 0.1};
  app.add_option("--config", config, "crane model YAML (with its hydraulics section)")
      ->check(CLI::ExistingFile);
  app.add_option("--listen", listen, "address to listen on (loopback unless told otherwise)");
  app.add_option("--port", port, "TCP port (0: any free port, printed at start)");
  std::string tls;
  app.add_option("--tls", tls,
                 "Modbus/TCP Security: serve TLS only, with ca.pem, cert.pem, key.pem of this "
                 "folder (cranepick-pki tls ... server; docs/security.md)");
  app.add_option("--speed", speed, "simulated time per real time")->check(CLI::PositiveNumber);
  app.add_option("--initial", initial,
                 "initial slew_deg boom_deg jib_deg telescope_m rotator_deg grapple_m")
      ->expected(6);
  CLI11_PARSE(app, argc, argv);
  try {
    using cranepick::Radians;
    const cranepick::plc::AxisValues start = {Radians(initial[0]), Radians(initial[1]),
                                              Radians(initial[2]), initial[3],
                                              Radians(initial[4]), initial[5]};
    cranepick::plc::PlcCore core(cranepick::sim::LoadCranePlcConfig(config), start);
    cranepick::plc::EmulatorServer server(
        core, listen, port,
        tls.empty() ? cranepick::plc::TlsSettings{} : cranepick::plc::TlsFolder(tls));
    server.SetLog([](const std::string& line) {
      std::printf("plc-emulator: %s\n", line.c_str());
      std::fflush(stdout);
    });
    cranepick::plc::ScanRunner runner(core, speed);
    runner.Start();
    server.Start();
    std::printf("plc-emulator: listening on %s:%u (%s), scan %.0f Hz, speed %.2f\n", listen.c_str(),
                server.port(), server.tls() ? "Modbus/TCP Security, TLS" : "plain Modbus/TCP",
                1.0 / core.config().scan_period, speed);
    std::fflush(stdout);
    cranepick::WaitForTerminationSignal(signals, std::chrono::milliseconds(200),
                                        [] { return true; });
    server.Stop();
    runner.Stop();
    std::printf("plc-emulator: stopped after %llu scans (%llu overruns)\n",
                static_cast<unsigned long long>(runner.scans()),
                static_cast<unsigned long long>(runner.overruns()));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plc-emulator: %s\n", e.what());
    return 2;
  }
}
