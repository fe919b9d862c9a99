// plc-cli: a hand tool for the PLC link. Connects, enables, moves the crane to a configuration,
// prints the feedback, and holds there until interrupted (or for --seconds).

#include <chrono>
#include <cstdio>
#include <exception>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/angles.h"
#include "common/install_paths.h"
#include "common/signals.h"
#include "kinematics/crane_model.h"
#include "plc/client.h"
#include "plc/registers.h"

namespace {

void Print(const char* what, const cranepick::plc::Feedback& f) {
  std::printf("plc-cli: %s status=0x%04x joints(deg,m)= %.2f %.2f %.2f %.3f %.2f %.3f\n", what,
              f.status, cranepick::Degrees(f.joint[0]), cranepick::Degrees(f.joint[1]),
              cranepick::Degrees(f.joint[2]), f.joint[3], cranepick::Degrees(f.joint[4]),
              f.joint[5]);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  // Before the client's I/O thread starts, so that only this thread takes SIGINT and SIGTERM.
  const sigset_t signals = cranepick::BlockTerminationSignals();
  CLI::App app{"Move the crane through the PLC link and hold."};
  std::string config = cranepick::DefaultConfig("crane.yaml");
  cranepick::plc::ClientOptions options;
  std::vector<double> target;
  double seconds = 0.0;
  app.add_option("--config", config, "crane model YAML (for the joint limits)")
      ->check(CLI::ExistingFile);
  app.add_option("--host", options.host, "PLC address");
  app.add_option("--port", options.port, "PLC port");
  app.add_option("--rate", options.rate_hz, "cycle rate, Hz");
  app.add_option("--target", target, "slew_deg boom_deg jib_deg telescope_m rotator_deg grapple_m")
      ->expected(6);
  app.add_option("--seconds", seconds, "hold this long, then stop (0: until interrupted)");
  CLI11_PARSE(app, argc, argv);
  try {
    // The joint limits and the grapple's opening range, as the crane model gives them.
    const cranepick::kinematics::CraneModel crane = cranepick::kinematics::LoadCraneModel(config);
    for (int i = 0; i < cranepick::kinematics::kNumJoints; ++i) {
      options.min[i] = crane.limits[i].min;
      options.max[i] = crane.limits[i].max;
    }
    const int grapple = static_cast<int>(cranepick::plc::Axis::kGrapple);
    options.min[grapple] = crane.grapple.min_opening;
    options.max[grapple] = crane.grapple.max_opening;
    cranepick::plc::Client client(options);
    if (const std::string error = client.Configure(); !error.empty()) {
      std::fprintf(stderr, "plc-cli: %s\n", error.c_str());
      return 1;
    }
    if (const std::string error = client.Activate(); !error.empty()) {
      std::fprintf(stderr, "plc-cli: %s\n", error.c_str());
      return 1;
    }
    Print("active", client.LatestFeedback()->feedback);
    if (!target.empty()) {
      client.SetTarget({cranepick::Radians(target[0]), cranepick::Radians(target[1]),
                        cranepick::Radians(target[2]), target[3], cranepick::Radians(target[4]),
                        target[5]});
      std::printf("plc-cli: moving\n");
      std::fflush(stdout);
    }
    const auto start = std::chrono::steady_clock::now();
    cranepick::WaitForTerminationSignal(signals, std::chrono::milliseconds(200), [&] {
      if (const auto sample = client.LatestFeedback()) Print("feedback", sample->feedback);
      return seconds <= 0.0 ||
             std::chrono::steady_clock::now() - start < std::chrono::duration<double>(seconds);
    });
    client.Deactivate();
    client.Shutdown();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plc-cli: %s\n", e.what());
    return 2;
  }
}
