// crane-sequencer: the motion sequencer (docs/sequencer.md). Picks logs until graspd finds no
// grasp, over the PLC link (Modbus/TCP) and graspd's detection service (DDS).
//
//   crane-sequencer --config deploy/config/sequencer.yaml [--crane deploy/config/crane.yaml]
//                   [--plc HOST:PORT] [--domain D] [--speed K] [--max-attempts N]
//                   [--run-id ID] [--no-sanity-checks] [--report FILE] [--dds-security DIR]
//
// Publishes crane/state and crane/pick_events. SIGTERM or SIGINT: the crane holds, the run ends.
// systemd: READY=1 once the PLC link and DDS are up, STATUS= per state, STOPPING=1 at the end.
// Ends with one line "crane-sequencer: end=<reason> attempts=A completed=C detections=D ...".
// Exit 0: the run ended normally (no grasp left, attempt limit, stop requested); 1: it ended on
// a failure (motion, detection, PLC); 2: bad configuration or command line.

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <exception>
#include <fstream>
#include <optional>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <signal.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include "common/angles.h"
#include "common/config.h"
#include "common/install_paths.h"
#include "common/realtime.h"
#include "common/signals.h"
#include "kinematics/crane_model.h"
#include "messaging/dds.h"
#include "plc/client.h"
#include "sequencer/config.h"
#include "sequencer/dds_links.h"
#include "sequencer/report.h"
#include "sequencer/sequencer.h"

namespace {

using namespace cranepick::sequencer;  // NOLINT(google-build-using-namespace)

void Say(const std::string& line) {
  std::fprintf(stderr, "crane-sequencer: %s\n", line.c_str());
  std::fflush(stderr);
}

/// Forwards to the DDS monitor, tells systemd the state and logs every pick event.
class Observer final : public SequencerObserver {
 public:
  explicit Observer(DdsMonitor& monitor) : monitor_(monitor) {}
  void OnState(std::string_view state) override {
    monitor_.OnState(state);
    sd_notifyf(0, "STATUS=%.*s", static_cast<int>(state.size()), state.data());
  }
  void OnPickEvent(const PickEvent& event) override {
    monitor_.OnPickEvent(event);
    std::string line = "attempt " + std::to_string(event.attempt) + " " + event.phase;
    if (event.grasp) {
      char grasp[128];
      std::snprintf(grasp, sizeof grasp, " at (%.3f, %.3f, %.3f) m yaw %.1f deg opening %.3f m",
                    event.grasp->grasp.p_WG.x(), event.grasp->grasp.p_WG.y(),
                    event.grasp->grasp.p_WG.z(), cranepick::Degrees(event.grasp->grasp.yaw),
                    event.grasp->grasp.opening);
      line += grasp;
    }
    if (!event.outcome.empty()) line += ": " + event.outcome;
    Say(line);
  }

 private:
  DdsMonitor& monitor_;
};

/// "HOST:PORT" into the link settings; throws CLI::ValidationError naming the value.
void ParsePlcAddress(const std::string& text, PlcLinkSettings& plc) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) {
    throw CLI::ValidationError("--plc", "'" + text + "' is not HOST:PORT");
  }
  int port = 0;
  try {
    std::size_t used = 0;
    port = std::stoi(text.substr(colon + 1), &used);
    if (used != text.size() - colon - 1) throw std::invalid_argument("trailing characters");
  } catch (const std::exception&) {
    throw CLI::ValidationError("--plc", "port in '" + text + "' is not a number");
  }
  if (port < 1 || port > 65535) {
    throw CLI::ValidationError("--plc", "port " + std::to_string(port) + " is outside 1..65535");
  }
  plc.host = text.substr(0, colon);
  plc.port = static_cast<std::uint16_t>(port);
}

std::string DefaultRunId() {
  return "run-" + std::to_string(std::time(nullptr)) + "-" + std::to_string(getpid());
}

}  // namespace

int main(int argc, char** argv) {
  // Signals are read by sigtimedwait on the main thread: block them before our threads start
  // (Cyclone's and the PLC client's included), so that they inherit the mask.
  const sigset_t signals = cranepick::BlockTerminationSignals();

  CLI::App app{"crane-sequencer: pick logs until detection finds no grasp"};
  std::string config_file;
  std::string crane_file = cranepick::DefaultConfig("crane.yaml");
  std::string plc_address;
  std::optional<std::uint32_t> domain;
  std::optional<double> speed;
  std::optional<int> max_attempts;
  std::string run_id = DefaultRunId();
  bool no_sanity_checks = false;
  std::string report_file;
  app.add_option("--config", config_file, "sequencer.yaml")->required()->check(CLI::ExistingFile);
  app.add_option("--crane", crane_file, "crane model YAML (with the PLC's scan rate)")
      ->check(CLI::ExistingFile);
  app.add_option("--plc", plc_address, "PLC address HOST:PORT (overrides plc.host, plc.port)");
  std::string dds_security;
  app.add_option("--dds-security", dds_security,
                 "DDS Security participant folder (overrides dds.security; docs/security.md)");
  app.add_option("--domain", domain, "DDS domain id (overrides dds.domain)")
      ->check(CLI::Range(0, 232));
  app.add_option("--speed", speed,
                 "simulated time per real time of the world (overrides run.speed)")
      ->check(CLI::Range(0.01, 1000.0));
  app.add_option("--max-attempts", max_attempts,
                 "picks per run, 0 unlimited (overrides run.max_attempts)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--run-id", run_id, "run id in pick events and the report");
  app.add_flag("--no-sanity-checks", no_sanity_checks,
               "choose candidates whatever detection's sanity checks said");
  app.add_option("--report", report_file, "write the run's result as JSON here");
  CLI11_PARSE(app, argc, argv);

  SequencerConfig config;
  std::optional<cranepick::dds::ParticipantSecurity> security;
  cranepick::kinematics::CraneModel model;
  double scan_period = 0.0;
  try {
    const auto crane = cranepick::ConfigNode::LoadFile(crane_file);
    model = cranepick::kinematics::ParseCraneModel(crane);
    scan_period = ParsePlcScanPeriod(crane);
    config = LoadSequencerConfig(config_file, model);
    if (!plc_address.empty()) ParsePlcAddress(plc_address, config.plc);
    if (domain) config.dds.domain = *domain;
    if (speed) config.speed = *speed;
    if (max_attempts) config.max_attempts = *max_attempts;
    if (no_sanity_checks) config.detect.sanity_checks = false;
    if (!dds_security.empty()) config.dds.security.folder = dds_security;
    security = cranepick::dds::DaemonSecurity(config.dds.security, "crane-sequencer");
    Say(cranepick::dds::SecurityLogLine(security, config.dds.security));
  } catch (const CLI::ValidationError& e) {
    Say(e.what());
    return 2;
  } catch (const std::exception& e) {
    Say(e.what());
    return 2;
  }

  // Real time for the PLC cycle (docs/deploy.md): memory first, so the cycle thread's stack is
  // locked too; either may be refused, and the run goes on with a warning in the log.
  if (config.plc.lock_memory) {
    const cranepick::RealtimeResult locked = cranepick::LockProcessMemory();
    Say(std::string(locked.granted ? "" : "warning: ") + locked.message);
  }

  try {
    const cranepick::dds::Participant participant(config.dds.domain,
                                                  security ? &*security : nullptr);
    DdsDetectionSource detector(participant);
    cranepick::plc::Client client(MakeClientOptions(config, model));
    DdsMonitor monitor(participant, client, config.dds.state_rate_hz);
    Observer observer(monitor);

    const std::string configured = client.Configure(config.plc.connect_timeout);
    if (config.plc.realtime_priority != 0) {
      const cranepick::RealtimeResult rt = client.realtime();
      Say(std::string(rt.granted ? "PLC cycle thread: " : "warning: PLC cycle thread: ") +
          rt.message);
    }
    if (!configured.empty()) {
      Say(configured);
      Say("end=plc_unavailable attempts=0 completed=0 detections=0");
      return 1;
    }
    Sequencer sequencer(config, model, client, detector, scan_period, run_id, &observer);

    char ready[160];
    std::snprintf(ready, sizeof ready,
                  "run %s: PLC %s:%u, DDS domain %u, speed %.2f, max attempts %d", run_id.c_str(),
                  config.plc.host.c_str(), config.plc.port, config.dds.domain, config.speed,
                  config.max_attempts);
    sd_notifyf(0, "READY=1\nSTATUS=%s", ready);
    Say(ready);

    // The run goes on a thread of its own; the main thread waits for the signals. A process
    // signal goes to the main thread first when it waits for it: other threads that libraries
    // start before main() (OpenBLAS's, under OpenCV) do not have them blocked.
    std::atomic<bool> finished{false};
    RunResult result;
    std::thread run([&] {
      result = sequencer.Run();
      finished = true;
    });
    while (!finished) {
      const int signal = cranepick::WaitForTerminationSignal(
          signals, std::chrono::milliseconds(100), [&finished] { return !finished; });
      if (signal != 0) {
        Say(std::string(signal == SIGTERM ? "SIGTERM" : "SIGINT") + ": holding the crane");
        sd_notify(0, "STOPPING=1\nSTATUS=stopping");
        sequencer.RequestStop();
      }
    }
    run.join();
    sd_notify(0, "STOPPING=1\nSTATUS=run ended");
    client.Shutdown();

    for (const SafeStopRecord& stop : result.resumed_stops) {
      Say("went on after a safe stop in '" + stop.segment + "': " + stop.reason + "; " +
          stop.raise_note);
    }
    if (result.safe_stop) {
      Say("safe stop in '" + result.safe_stop->segment + "': " + result.safe_stop->reason + "; " +
          result.safe_stop->raise_note);
    }
    if (!report_file.empty()) {
      std::ofstream out(report_file);
      out << ToJson(result, run_id).dump(2) << "\n";
      if (!out) Say("cannot write the report to " + report_file);
    }
    Say(SummaryLine(result) + " detail=\"" + result.detail + "\"");
    const bool normal = result.reason == EndReason::kNoGrasp ||
                        result.reason == EndReason::kAttemptLimit ||
                        result.reason == EndReason::kStopped;
    return normal ? 0 : 1;
  } catch (const std::exception& e) {
    Say(e.what());
    return 1;
  }
}
