// crane-view: the operator's read-only live page of what the crane sees and does (docs/view.md).
//
//   crane-view [--config view.yaml] [--domain N] [--listen ADDRESS] [--port P]
//              [--dds-security DIR] [--replay DIR [--replay-period-ms T]]
//
// Reads camera/rgbd, the detection replies, crane/state, crane/pick_events, sim/world_events and
// graspd/status; serves the page on http://ADDRESS:PORT/ (127.0.0.1:8088 by default) and the live
// picture on ws://ADDRESS:PORT/ws. Writes nothing to DDS and nothing to the PLC. Says
// With --replay, no DDS at all: graspd's --record folder DIR is played into the page, one request
// every T ms (1000), over and over. Says "crane-view: serving http://…" when ready (and READY=1 to
// systemd); SIGTERM or SIGINT end it.

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <systemd/sd-daemon.h>

#include "common/config.h"
#include "common/install_paths.h"
#include "common/signals.h"
#include "kinematics/crane_model.h"
#include "kinematics/waypoints.h"
#include "messaging/dds.h"
#include "messaging/dds_security.h"
#include "messaging/dds_security_config.h"
#include "view/replay.h"
#include "view/view_feed.h"
#include "view/view_model.h"
#include "view/view_server.h"

namespace {

using namespace cranepick;

struct ViewConfig {
  view::ViewServerOptions server;
  view::ViewFeedOptions feed;
  view::ViewSettings settings;
  std::uint32_t domain = 0;
  dds::SecuritySettings security;
};

/// A path in the config, relative to the config's own folder.
std::filesystem::path Beside(const std::filesystem::path& config, const std::string& file) {
  const std::filesystem::path path(file);
  return path.is_absolute() ? path : config.parent_path() / path;
}

ViewConfig LoadViewConfig(const std::filesystem::path& file) {
  const ConfigNode root = ConfigNode::LoadFile(file);
  root.ExpectOnlyKeys({"listen", "dds", "view", "crane", "sequencer"});
  ViewConfig c;
  const ConfigNode listen = root.Child("listen");
  listen.ExpectOnlyKeys({"address", "port", "max_connections", "request_timeout_ms"});
  c.server.address = listen.String("address");
  c.server.port = static_cast<unsigned short>(listen.Integer("port", 1, 65535));
  c.server.max_connections = listen.Integer("max_connections", 1, 1000);
  c.server.request_timeout =
      std::chrono::milliseconds(listen.Integer("request_timeout_ms", 100, 600000));
  const ConfigNode dds = root.Child("dds");
  dds.ExpectOnlyKeys({"domain", "security", "allow_insecure"});
  c.domain = static_cast<std::uint32_t>(dds.Integer("domain", 0, 232));
  c.security = dds::ParseSecuritySettings(dds, std::filesystem::absolute(file).parent_path());
  const ConfigNode view = root.Child("view");
  view.ExpectOnlyKeys(
      {"push_period_ms", "max_frame_rate_hz", "jpeg_quality", "depth_min_m", "depth_max_m"});
  c.server.push_period = std::chrono::milliseconds(view.Integer("push_period_ms", 10, 10000));
  c.feed.max_frame_rate_hz = view.NumberIn("max_frame_rate_hz", 0.1, 60.0);
  c.settings.jpeg_quality = view.Integer("jpeg_quality", 10, 100);
  c.settings.depth_min_m = view.NumberIn("depth_min_m", 0.0, 100.0);
  c.settings.depth_max_m = view.NumberIn("depth_max_m", 0.0, 100.0);
  if (!(c.settings.depth_max_m > c.settings.depth_min_m)) {
    view.Fail("depth_max_m", "must lie above depth_min_m");
  }
  c.settings.crane =
      kinematics::ParseCraneModel(ConfigNode::LoadFile(Beside(file, root.String("crane"))));
  const ConfigNode sequencer = ConfigNode::LoadFile(Beside(file, root.String("sequencer")));
  c.settings.cell = kinematics::ParseCellLayout(sequencer.Child("cell"));
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  const sigset_t signals = BlockTerminationSignals();
  CLI::App app{"crane-view: the operator's read-only live page"};
  std::string config_file = DefaultConfig("view.yaml");
  std::optional<std::uint32_t> domain;
  std::optional<std::string> address;
  std::optional<int> port;
  std::string dds_security;
  app.add_option("--config", config_file, "view.yaml")->check(CLI::ExistingFile);
  app.add_option("--domain", domain, "DDS domain id (overrides dds.domain)")
      ->check(CLI::Range(0, 232));
  app.add_option("--listen", address, "address to serve on (overrides listen.address)");
  app.add_option("--port", port, "port to serve on, 0 for any free one (overrides listen.port)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--dds-security", dds_security,
                 "DDS Security participant folder (overrides dds.security; docs/security.md)");
  std::string replay_dir;
  int replay_period_ms = 1000;
  app.add_option("--replay", replay_dir, "play graspd's --record folder into the page (no DDS)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--replay-period-ms", replay_period_ms, "one recorded request every T ms")
      ->check(CLI::Range(10, 600000))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    ViewConfig config = LoadViewConfig(config_file);
    if (domain) config.domain = *domain;
    if (address) config.server.address = *address;
    if (port) config.server.port = static_cast<unsigned short>(*port);
    if (!dds_security.empty()) config.security.folder = dds_security;
    view::ViewModel model(config.settings);
    std::optional<dds::ParticipantSecurity> security;
    std::optional<dds::Participant> participant;
    std::optional<view::ViewFeed> feed;
    std::optional<view::Replay> replay;
    std::string source;
    if (replay_dir.empty()) {
      // As graspd and the sequencer: no security only on a loopback-only profile or when
      // dds.allow_insecure says so.
      security = dds::DaemonSecurity(config.security, "crane-view");
      std::printf("crane-view: %s\n", dds::SecurityLogLine(security, config.security).c_str());
      participant.emplace(config.domain, security ? &*security : nullptr);
      feed.emplace(*participant, model, config.feed);
      source =
          "DDS domain " + std::to_string(config.domain) + (security ? ", DDS Security on" : "");
    } else {
      replay.emplace(replay_dir, model, std::chrono::milliseconds(replay_period_ms));
      source = "replaying " + std::to_string(replay->records()) + " records of " + replay_dir;
    }
    view::ViewServer server(config.server, model);
    std::printf("crane-view: serving http://%s:%u/ (%s)\n", config.server.address.c_str(),
                server.port(), source.c_str());
    std::fflush(stdout);
    sd_notify(0, "READY=1\nSTATUS=serving");
    std::string reported;
    const int signal = WaitForTerminationSignal(signals, std::chrono::seconds(1), [&] {
      // A sample that did not decode is said once, not at frame rate.
      if (const std::string problem = feed ? feed->last_problem() : std::string();
          problem != reported) {
        std::fprintf(stderr, "crane-view: warning: %s\n", problem.c_str());
        reported = problem;
      }
      return true;
    });
    sd_notify(0, "STOPPING=1");
    const view::ViewServerStats stats = server.stats();
    std::printf(
        "crane-view: %s: stopping after %llu requests (%llu refused), %llu live clients, "
        "%llu messages, %llu frames taken, %llu shown, %llu skipped by slow clients\n",
        signal == SIGTERM ? "SIGTERM" : "SIGINT", static_cast<unsigned long long>(stats.requests),
        static_cast<unsigned long long>(stats.refused),
        static_cast<unsigned long long>(stats.websockets),
        static_cast<unsigned long long>(stats.messages),
        static_cast<unsigned long long>(feed ? feed->frames() : 0),
        static_cast<unsigned long long>(model.frame_version()),
        static_cast<unsigned long long>(stats.dropped));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crane-view: %s\n", e.what());
    return 1;
  }
}
