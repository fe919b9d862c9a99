// crane-sequencer as the process systemd runs: against graspd (a real process, the shipped model,
// a crane-sim scene as its frames) over loopback DDS and the emulated PLC over loopback TCP; the
// test listens to crane/state and crane/pick_events like a monitor would.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cranepick_idl/CraneState.h"
#include "idl/topics.h"
#include "messaging/dds.h"
#include "tests/sequencer/sequencer_test_support.h"

namespace cranepick::sequencer {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using namespace testing;  // NOLINT(google-build-using-namespace)
using cranepick::testing::TempDir;

// DDS domains of these tests (every DDS test has its own, tests/ greps for the others).
constexpr std::uint32_t kDomainPick = 170;
constexpr std::uint32_t kDomainSigterm = 171;

/// The shipped sequencer.yaml with a link deadline fit for a loaded test machine.
std::string TestSequencerYaml() {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"));
  const std::string from = "transaction_timeout_ms: 100";
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::runtime_error("sequencer.yaml changed: " + from);
  return text.replace(at, from.size(), "transaction_timeout_ms: 250");
}

/// What a monitor sees on crane/pick_events and crane/state.
class Monitor {
 public:
  explicit Monitor(std::uint32_t domain)
      : participant_(domain),
        event_topic_(participant_, cranepick_msg_PickEvent_desc, idl::kPickEventTopic),
        state_topic_(participant_, cranepick_msg_CraneState_desc, idl::kCraneStateTopic),
        events_(participant_, event_topic_, dds::ReliableQos(64)),
        states_(participant_, state_topic_, dds::LatestOnlyQos()) {
    thread_ = std::thread([this] {
      while (running_) {
        events_.TakeEach([&](const cranepick_msg_PickEvent& e, const dds_sample_info_t&) {
          const std::lock_guard lock(mutex_);
          phases_.emplace_back(e.phase);
          run_ids_.emplace_back(e.run_id);
          if (std::string(e.phase) == "close") close_p_WG_ = {e.p_WG.x, e.p_WG.y, e.p_WG.z};
        });
        states_.TakeEach([&](const cranepick_msg_CraneState& s, const dds_sample_info_t&) {
          const std::lock_guard lock(mutex_);
          ++state_samples_;
          sequencer_states_.emplace_back(s.sequencer_state);
          if ((s.plc_status & plc::status::kEnabled) != 0) ++enabled_samples_;
        });
        std::this_thread::sleep_for(5ms);
      }
    });
  }
  ~Monitor() {
    running_ = false;
    thread_.join();
  }
  Monitor(const Monitor&) = delete;
  Monitor& operator=(const Monitor&) = delete;

  std::vector<std::string> phases() const {
    const std::lock_guard lock(mutex_);
    return phases_;
  }
  std::vector<std::string> run_ids() const {
    const std::lock_guard lock(mutex_);
    return run_ids_;
  }
  bool SawState(const std::string& state) const {
    const std::lock_guard lock(mutex_);
    return std::find(sequencer_states_.begin(), sequencer_states_.end(), state) !=
           sequencer_states_.end();
  }
  int enabled_samples() const {
    const std::lock_guard lock(mutex_);
    return enabled_samples_;
  }
  Eigen::Vector3d close_p_WG() const {
    const std::lock_guard lock(mutex_);
    return close_p_WG_;
  }

 private:
  dds::Participant participant_;
  dds::Topic event_topic_;
  dds::Topic state_topic_;
  dds::Reader<cranepick_msg_PickEvent> events_;
  dds::Reader<cranepick_msg_CraneState> states_;
  mutable std::mutex mutex_;
  std::vector<std::string> phases_;
  std::vector<std::string> run_ids_;
  std::vector<std::string> sequencer_states_;
  int state_samples_ = 0;
  int enabled_samples_ = 0;
  Eigen::Vector3d close_p_WG_ = Eigen::Vector3d::Zero();
  std::atomic<bool> running_{true};
  std::thread thread_;
};

int ExitCode(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

TEST(CraneSequencerProcessTest, PicksWhatGraspdDetectsAndPublishesStateAndEvents) {
  TempDir dir;
  // A pile for graspd's frames (the PLC's world stays empty: the grapple closes on nothing).
  {
    cranepick::testing::ChildProcess render(
        cranepick::testing::BinDir() / "crane-sim",
        {"render", "--out", (dir / "scene").string(), "--seed", "3", "--min-logs", "5",
         "--max-logs", "9", "--camera", cranepick::testing::RepoFile("deploy/config/camera.yaml"),
         "--sequencer", cranepick::testing::RepoFile("deploy/config/sequencer.yaml")},
        dir / "render.log");
    ASSERT_EQ(ExitCode(render.Wait()), 0) << cranepick::testing::ReadFile(dir / "render.log");
  }
  cranepick::testing::ChildProcess graspd(
      cranepick::testing::BinDir() / "graspd",
      {"--config", cranepick::testing::RepoFile("deploy/config/graspd.yaml"), "--domain",
       std::to_string(kDomainPick), "--source", "files", "--frames-dir", (dir / "scene").string()},
      dir / "graspd.log");
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] {
        return cranepick::testing::ReadFile(dir / "graspd.log").find("ready:") !=
                   std::string::npos ||
               !graspd.Running();
      },
      90s));
  ASSERT_TRUE(graspd.Running()) << cranepick::testing::ReadFile(dir / "graspd.log");

  Emulator emulator;
  Monitor monitor(kDomainPick);
  { std::ofstream(dir / "sequencer.yaml") << TestSequencerYaml(); }
  cranepick::testing::ChildProcess sequencer(
      cranepick::testing::BinDir() / "crane-sequencer",
      {"--config", (dir / "sequencer.yaml").string(), "--crane",
       cranepick::testing::RepoFile("deploy/config/crane.yaml"), "--plc",
       "127.0.0.1:" + std::to_string(emulator.port()), "--domain", std::to_string(kDomainPick),
       "--speed", std::to_string(kSpeed), "--max-attempts", "1", "--run-id", "process-test",
       "--report", (dir / "report.json").string()},
      dir / "sequencer.log");
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return !sequencer.Running(); }, 180s))
      << cranepick::testing::ReadFile(dir / "sequencer.log");
  const std::string log = cranepick::testing::ReadFile(dir / "sequencer.log");
  EXPECT_EQ(ExitCode(sequencer.Wait()), 0) << log;
  EXPECT_THAT(log, HasSubstr("crane-sequencer: end=attempt_limit attempts=1 completed=1"));

  std::ifstream report_file(dir / "report.json");
  const nlohmann::json report = nlohmann::json::parse(report_file);
  EXPECT_EQ(report["end"], "attempt_limit");
  EXPECT_EQ(report["run_id"], "process-test");
  ASSERT_EQ(report["attempts"].size(), 1u);
  EXPECT_TRUE(report["attempts"][0]["completed"].get<bool>());
  const auto commanded = report["attempts"][0]["commanded_p_WG_m"].get<std::vector<double>>();

  // Events arrive once the monitor has them (reliable; allow for delivery).
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return monitor.phases().size() >= 6; }, 10s));
  EXPECT_THAT(monitor.phases(),
              ::testing::ElementsAre("detect", "approach", "close", "lift", "release", "done"));
  for (const std::string& id : monitor.run_ids()) EXPECT_EQ(id, "process-test");
  EXPECT_NEAR(monitor.close_p_WG().x(), commanded[0], 1e-9);
  EXPECT_NEAR(monitor.close_p_WG().z(), commanded[2], 1e-9);
  EXPECT_TRUE(monitor.SawState("descend_pick"));
  EXPECT_TRUE(monitor.SawState("park"));
  EXPECT_GT(monitor.enabled_samples(), 0);
  // The crane holds after the run: the PLC is no longer enabled (from its next cycle after the
  // sequencer's last write, which on a loaded machine may come after the sequencer has exited).
  EXPECT_TRUE(cranepick::testing::WaitFor(
      [&] { return (emulator.core().feedback().status & plc::status::kEnabled) == 0; }, 2s))
      << "the PLC is still enabled 2 s after the sequencer ended";
}

// Also asks for real time on the PLC cycle thread (priority 1): the log says what came of it.
TEST(CraneSequencerProcessTest, SigtermHoldsTheCraneAndEndsTheRun) {
  TempDir dir;
  Emulator emulator;
  Monitor monitor(kDomainSigterm);
  std::string yaml = TestSequencerYaml();
  const std::string off = "realtime_priority: 0 ";
  ASSERT_NE(yaml.find(off), std::string::npos) << "sequencer.yaml changed: " << off;
  yaml.replace(yaml.find(off), off.size(), "realtime_priority: 1 ");
  { std::ofstream(dir / "sequencer.yaml") << yaml; }
  cranepick::testing::ChildProcess sequencer(
      cranepick::testing::BinDir() / "crane-sequencer",
      {"--config", (dir / "sequencer.yaml").string(), "--crane",
       cranepick::testing::RepoFile("deploy/config/crane.yaml"), "--plc",
       "127.0.0.1:" + std::to_string(emulator.port()), "--domain", std::to_string(kDomainSigterm),
       "--speed", std::to_string(kSpeed)},
      dir / "sequencer.log");
  // SIGTERM while it parks (G rising from below the safe height).
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] { return monitor.SawState("raise") || !sequencer.Running(); }, 60s))
      << cranepick::testing::ReadFile(dir / "sequencer.log");
  sequencer.Signal(SIGTERM);
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return !sequencer.Running(); }, 30s));
  const std::string log = cranepick::testing::ReadFile(dir / "sequencer.log");
  EXPECT_EQ(ExitCode(sequencer.Wait()), 0) << log;
  EXPECT_THAT(log, HasSubstr("SIGTERM: holding the crane"));
  EXPECT_THAT(log, HasSubstr("end=stopped attempts=0"));
  EXPECT_EQ(emulator.core().feedback().status & plc::status::kEnabled, 0);
  // Granted (root, or a LimitRTPRIO grant) or refused with what to grant: never silent.
  EXPECT_THAT(log, ::testing::AnyOf(
                       HasSubstr("crane-sequencer: PLC cycle thread: SCHED_FIFO priority 1\n"),
                       HasSubstr("warning: PLC cycle thread: SCHED_FIFO priority 1 not granted")));
}

TEST(CraneSequencerProcessTest, BadCommandLineAndConfigAreRefusedNamingTheProblem) {
  TempDir dir;
  {
    cranepick::testing::ChildProcess bad_plc(
        cranepick::testing::BinDir() / "crane-sequencer",
        {"--config", cranepick::testing::RepoFile("deploy/config/sequencer.yaml"), "--crane",
         cranepick::testing::RepoFile("deploy/config/crane.yaml"), "--plc", "localhost"},
        dir / "plc.log");
    EXPECT_EQ(ExitCode(bad_plc.Wait()), 2);
    EXPECT_THAT(cranepick::testing::ReadFile(dir / "plc.log"),
                HasSubstr("'localhost' is not HOST:PORT"));
  }
  { std::ofstream(dir / "bad.yaml") << "cell: {}\n"; }
  cranepick::testing::ChildProcess bad_config(
      cranepick::testing::BinDir() / "crane-sequencer",
      {"--config", (dir / "bad.yaml").string(), "--crane",
       cranepick::testing::RepoFile("deploy/config/crane.yaml")},
      dir / "config.log");
  EXPECT_EQ(ExitCode(bad_config.Wait()), 2);
  EXPECT_THAT(cranepick::testing::ReadFile(dir / "config.log"), HasSubstr("bad.yaml: "));
}

}  // namespace
}  // namespace cranepick::sequencer
