// The PLC link over loopback: cranepick's client against the emulated PLC, real TCP sockets.

#include <chrono>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "plc/client.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "tests/plc/plc_test_support.h"

namespace cranepick::plc {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;
using testing::kDeg;

/// An emulated PLC on loopback: core, Modbus server and real-time scan runner.
struct Emulator {
  Emulator(const PlcConfig& config, const AxisValues& start, std::uint16_t port = 0)
      : core(config, start), server(core, "127.0.0.1", port), runner(core) {
    runner.Start();
    server.Start();
  }
  ~Emulator() {
    server.Stop();
    runner.Stop();
  }
  PlcCore core;
  EmulatorServer server;
  ScanRunner runner;
};

class PlcLinkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    emulator_ = std::make_unique<Emulator>(config_, testing::StartPose());
    client_ = std::make_unique<Client>(testing::OptionsFor(config_, emulator_->server.port()));
    ASSERT_EQ(client_->Configure(5s), "");
    ASSERT_EQ(client_->Activate(5s), "");
  }

  AxisValues Moved() const {
    AxisValues target = testing::StartPose();
    target[0] = 15 * kDeg;
    target[1] = 30 * kDeg;
    target[3] = 0.2;
    return target;
  }

  PlcConfig config_ = testing::DefaultPlcConfig();
  std::unique_ptr<Emulator> emulator_;
  std::unique_ptr<Client> client_;
};

TEST_F(PlcLinkTest, StepSetpointIsReachedWithinTolerance) {
  EXPECT_EQ(client_->state(), LinkState::kActive);
  client_->SetTarget(Moved());
  const WaitOutcome outcome = client_->WaitInPosition(testing::Tolerances(config_), 200ms, 15s);
  ASSERT_TRUE(outcome.ok()) << outcome.reason;
  const Feedback f = client_->LatestFeedback()->feedback;
  for (int i = 0; i < kNumAxes; ++i) {
    EXPECT_NEAR(f.joint[i], Moved()[i], config_.axes[i].hydraulics.in_position) << AxisName(i);
  }
  EXPECT_LT(client_->LatestFeedback()->age(), 100ms);
  EXPECT_GT(client_->stats().cycles, 50u);
}

TEST_F(PlcLinkTest, RecordedReferenceRampsLinearly) {
  AxisValues target = testing::StartPose();
  target[0] = 20 * kDeg;  // slew at 25°/s: 0.8 s of ramp
  client_->SetTarget(target);
  std::vector<std::pair<std::uint32_t, double>> ramp;  // (scan, reference)
  std::uint64_t last_cycle = 0;
  const auto until = std::chrono::steady_clock::now() + 1500ms;
  while (std::chrono::steady_clock::now() < until) {
    const auto sample = client_->LatestFeedback();
    if (sample && sample->cycle != last_cycle) {
      last_cycle = sample->cycle;
      ramp.emplace_back(sample->feedback.scan_counter, sample->feedback.reference[0]);
    }
    std::this_thread::sleep_for(2ms);
  }
  // Samples strictly inside the ramp lie on one line of slope rate·dt per scan. The ramp starts
  // from the reference at activation (the measured slew, noise included), which the first sample
  // shows unless the ramp had already begun.
  ASSERT_FALSE(ramp.empty());
  const double start = ramp.front().second;
  std::vector<std::pair<std::uint32_t, double>> inside;
  for (const auto& s : ramp) {
    if (s.second > start + 1e-4 && s.second < target[0] - 1e-4) inside.push_back(s);
  }
  ASSERT_GE(inside.size(), 20u) << "too few samples on the ramp";
  const double per_scan = config_.axes[0].max_rate * config_.scan_period;
  for (const auto& s : inside) {
    const double expected = inside.front().second + per_scan * (s.first - inside.front().first);
    EXPECT_NEAR(s.second, expected, 1e-5) << "scan " << s.first;
  }
  EXPECT_NEAR(ramp.back().second, target[0], 1e-6);
}

TEST_F(PlcLinkTest, OutOfLimitSetpointsAreRefusedBeforeSending) {
  const AxisValues before = client_->target();
  AxisValues bad = testing::StartPose();
  bad[1] = 80 * kDeg;  // boom limit 65°
  std::string message = "(no exception)";
  try {
    client_->SetTarget(bad);
  } catch (const std::invalid_argument& e) {
    message = e.what();
  }
  EXPECT_THAT(message, HasSubstr("boom"));
  EXPECT_THAT(message, HasSubstr("nothing was sent"));
  EXPECT_EQ(client_->target(), before);
  const std::uint64_t cycle = client_->stats().cycles;
  ASSERT_TRUE(cranepick::testing::WaitFor([&] { return client_->stats().cycles > cycle + 5; }, 2s));
  EXPECT_NEAR(emulator_->core.command().setpoints[1], before[1], 1e-6);
  EXPECT_EQ(client_->stats().exceptions, 0u);
}

TEST_F(PlcLinkTest, WaitFailsWithLinkLostWhenThePlcGoesAway) {
  client_->SetTarget(Moved());
  std::thread stopper([this] {
    std::this_thread::sleep_for(300ms);
    emulator_.reset();
  });
  const WaitOutcome outcome = client_->WaitInPosition(testing::Tolerances(config_), 200ms, 10s);
  stopper.join();
  EXPECT_EQ(outcome.result, WaitResult::kLinkLost);
  EXPECT_THAT(outcome.reason, HasSubstr("PLC link lost"));
  EXPECT_TRUE(
      cranepick::testing::WaitFor([&] { return client_->state() == LinkState::kLinkLost; }, 2s));
}

TEST_F(PlcLinkTest, ReconnectsAfterTheEmulatorRestartsAndResumesWithoutAJump) {
  client_->SetTarget(Moved());
  ASSERT_TRUE(client_->WaitInPosition(testing::Tolerances(config_), 100ms, 15s).ok());
  const std::uint16_t port = emulator_->server.port();
  const AxisValues resting = emulator_->core.true_joints();
  emulator_.reset();
  ASSERT_TRUE(
      cranepick::testing::WaitFor([&] { return client_->state() == LinkState::kLinkLost; }, 2s));
  // The PLC comes back where the crane stands (hydraulics hold while it is off).
  emulator_ = std::make_unique<Emulator>(config_, resting, port);
  ASSERT_TRUE(
      cranepick::testing::WaitFor([&] { return client_->state() == LinkState::kActive; }, 5s));
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] { return (emulator_->core.feedback().status & status::kEnabled) != 0; }, 2s));
  EXPECT_GE(client_->stats().reconnects, 1u);
  // No jump: the client holds where the crane is, not at its old target, and nothing moves.
  const AxisValues target = client_->target();
  for (int i = 0; i < kNumAxes; ++i) {
    EXPECT_NEAR(target[i], resting[i], 3 * config_.axes[i].hydraulics.in_position) << AxisName(i);
  }
  std::this_thread::sleep_for(500ms);
  const AxisValues after = emulator_->core.true_joints();
  for (int i = 0; i < kNumAxes; ++i) {
    EXPECT_NEAR(after[i], resting[i], config_.axes[i].hydraulics.in_position) << AxisName(i);
  }
  // And it moves again when told to.
  AxisValues next = Moved();
  next[0] = 0.0;
  client_->SetTarget(next);
  const WaitOutcome outcome = client_->WaitInPosition(testing::Tolerances(config_), 100ms, 15s);
  EXPECT_TRUE(outcome.ok()) << outcome.reason;
}

TEST(PlcLink, WatchdogTripsAndHoldsWhenTheClientIsKilled) {
  const PlcConfig config = testing::DefaultPlcConfig();
  Emulator emulator(config, testing::StartPose());
  const auto log = std::filesystem::temp_directory_path() / "cranepick-plc-cli-kill.log";
  cranepick::testing::ChildProcess client(
      cranepick::testing::BinDir() / "plc-cli",
      {"--config", cranepick::testing::RepoFile("deploy/config/crane.yaml").string(), "--port",
       std::to_string(emulator.server.port()), "--target", "60", "20", "-60", "0.1", "0", "0.1"},
      log);
  // Wait until the crane slews under the client's command, then kill the client outright. Soon
  // after it starts: on a loaded machine a stalled client trips the watchdog by itself, and the
  // test is about the kill.
  ASSERT_TRUE(
      cranepick::testing::WaitFor([&] { return emulator.core.true_joints()[0] > 2 * kDeg; }, 10s))
      << cranepick::testing::ReadFile(log);
  client.Signal(SIGKILL);
  client.Wait();
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] { return (emulator.core.feedback().status & status::kWatchdogTripped) != 0; }, 1s));
  const Feedback tripped = emulator.core.feedback();
  EXPECT_FALSE(tripped.status & status::kEnabled);
  // Valves closed: the crane holds where it was when the watchdog tripped.
  const AxisValues held = emulator.core.true_joints();
  EXPECT_LT(held[0], 60 * kDeg);
  std::this_thread::sleep_for(400ms);
  for (int i = 0; i < kNumAxes; ++i) {
    EXPECT_EQ(emulator.core.true_joints()[i], held[i]) << AxisName(i);
    EXPECT_EQ(emulator.core.feedback().valve[i], 0.0) << AxisName(i);
  }
}

}  // namespace
}  // namespace cranepick::plc
