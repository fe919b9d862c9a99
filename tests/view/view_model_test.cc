// crane-view's model: what the page is told, from samples whose answers are known.

#include "view/view_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/angles.h"
#include "common/config.h"
#include "kinematics/forward_kinematics.h"
#include "plc/registers.h"
#include "tests/test_support.h"
#include "tests/view/view_test_support.h"

namespace cranepick::view {
namespace {

using ::testing::HasSubstr;

using testing::ShippedSettings;

nlohmann::json State(const ViewModel& model) { return nlohmann::json::parse(*model.StateJson()); }

TEST(ViewModel, Base64MatchesRfc4648) {
  const auto b = [](const std::string& s) {
    return Base64(std::vector<std::uint8_t>(s.begin(), s.end()));
  };
  EXPECT_EQ(b(""), "");
  EXPECT_EQ(b("f"), "Zg==");
  EXPECT_EQ(b("fo"), "Zm8=");
  EXPECT_EQ(b("foo"), "Zm9v");
  EXPECT_EQ(b("foob"), "Zm9vYg==");
  EXPECT_EQ(b("fooba"), "Zm9vYmE=");
  EXPECT_EQ(b("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64({0xff, 0xfe, 0x00}), "//4A");
}

TEST(ViewModel, ReadsTheChosenCandidateFromTheSequencersDetectEvent) {
  EXPECT_EQ(ChosenCandidate("OK: 12 candidates, chose 3"), 3);
  EXPECT_EQ(ChosenCandidate("OK: 12 candidates, chose 0"), 0);
  EXPECT_EQ(ChosenCandidate("OK: 4 candidates, none usable"), std::nullopt);
  EXPECT_EQ(ChosenCandidate("NO_GRASP"), std::nullopt);
}

messaging::DetectReply Reply(std::int64_t seq, int candidates) {
  messaging::DetectReply reply;
  reply.seq = seq;
  reply.status = messaging::DetectStatus::kOk;
  for (int i = 0; i < candidates; ++i) {
    detection::Candidate c;
    c.rect = {100.0 + i, 200.0, 40.0, 20.0, Radians(30.0)};  // theta in rad inside
    c.score = 0.9 - 0.1 * i;
    c.passed = i != 1;
    if (!c.passed) c.rejection = "two logs under the jaws";
    reply.candidates.push_back(c);
  }
  return reply;
}

TEST(ViewModel, TheReplyAndTheSequencersChoiceGoTogether) {
  ViewModel model(ShippedSettings());
  EXPECT_TRUE(State(model)["detection"].is_null());
  const std::uint64_t v0 = model.version();
  model.OnReply(Reply(7, 3));
  EXPECT_GT(model.version(), v0);
  PickEventView detect;
  detect.phase = "detect";
  detect.outcome = "OK: 3 candidates, chose 2";
  model.OnPickEvent(detect);
  nlohmann::json state = State(model);
  ASSERT_EQ(state["detection"]["candidates"].size(), 3u);
  EXPECT_EQ(state["detection"]["seq"], 7);
  EXPECT_EQ(state["detection"]["chosen"], 2);
  EXPECT_EQ(state["detection"]["candidates"][1]["passed"], false);
  EXPECT_EQ(state["detection"]["candidates"][1]["rejection"], "two logs under the jaws");
  EXPECT_NEAR(state["detection"]["candidates"][0]["theta_deg"].get<double>(), 30.0, 1e-9)
      << "the page draws degrees";

  // A newer reply is not the one the choice was made in: no chosen grasp until the sequencer says.
  model.OnReply(Reply(8, 2));
  state = State(model);
  EXPECT_EQ(state["detection"]["seq"], 8);
  EXPECT_TRUE(state["detection"]["chosen"].is_null());
}

TEST(ViewModel, CountsTable3AsCraneSimDoes) {
  ViewModel model(ShippedSettings());
  const auto grasp = [&](const std::string& outcome, const std::string& ideal) {
    WorldEventView e;
    e.grasp = true;
    e.outcome = outcome;
    e.ideal_outcome = ideal;
    e.logs_left = 5;
    model.OnWorldEvent(e);
  };
  const auto release = [&](bool in_container, int left) {
    WorldEventView e;
    e.grasp = false;
    e.in_container = in_container;
    e.logs_left = left;
    model.OnWorldEvent(e);
  };
  grasp("held", "held");
  release(true, 4);          // success
  grasp("slipped", "held");  // physical failure: the commanded grasp would have held
  grasp("jaws_on_other_log", "jaws_on_other_log");  // inaccurate detection
  grasp("held", "held");
  release(false, 4);  // dropped outside the container: physical failure
  const TableCounts t = model.table();
  EXPECT_EQ(t.attempts, 4);
  EXPECT_EQ(t.successes, 1);
  EXPECT_EQ(t.physical_failure, 2);
  EXPECT_EQ(t.inaccurate_detection, 1);
  EXPECT_EQ(t.logs_left, 4);
  EXPECT_EQ(State(model)["table"]["attempts"], 4);
}

TEST(ViewModel, DrawsTheCraneFromItsJointsByForwardKinematics) {
  const ViewSettings settings = ShippedSettings();
  ViewModel model(settings);
  CraneStateView s;
  s.stamp_s = 100.0;
  s.measured << 0.4, 0.6, -1.2, 0.2, 0.1, 0.15;
  s.plc_link = "active";
  s.plc_cycles = 1000;
  s.plc_status = plc::status::kEnabled | plc::status::kWatchdogTripped;
  model.OnCraneState(s);
  s.stamp_s = 103.0;
  s.plc_cycles = 1300;
  model.OnCraneState(s);
  const nlohmann::json crane = State(model)["crane"];
  const Eigen::Vector3d g = kinematics::ComputeGrapplePose(settings.crane, s.measured).p_WG;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(crane["points"]["grapple"][i].get<double>(), g[i], 1e-9);
  EXPECT_NEAR(crane["plc"]["cycle_hz"].get<double>(), 100.0, 1e-9);
  EXPECT_EQ(crane["plc"]["link"], "active");
  EXPECT_THAT(crane["plc"]["status_bits"].dump(), HasSubstr("watchdog_tripped"));
  EXPECT_THAT(crane["plc"]["status_bits"].dump(), HasSubstr("enabled"));
}

TEST(ViewModel, FramesBecomeTwoJpegImages) {
  ViewModel model(ShippedSettings());
  EXPECT_EQ(model.FrameJson(), nullptr);
  camera::RgbdFrame frame;
  frame.bgr = cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 200, 30));
  frame.depth = cv::Mat(48, 64, CV_32F, cv::Scalar(1.5f));
  frame.depth.at<float>(3, 3) = std::numeric_limits<float>::quiet_NaN();
  frame.stamp_s = 12.5;
  frame.frame_id = "zed-ceiling";
  model.OnFrame(frame, 1766400000.25);
  EXPECT_EQ(model.frame_version(), 1u);
  const nlohmann::json f = nlohmann::json::parse(*model.FrameJson());
  EXPECT_EQ(f["type"], "frame");
  EXPECT_EQ(f["width"], 64);
  EXPECT_EQ(f["frame_id"], "zed-ceiling");
  EXPECT_DOUBLE_EQ(f["stamp_s"].get<double>(), 12.5);
  EXPECT_DOUBLE_EQ(f["received_s"].get<double>(), 1766400000.25);
  EXPECT_THAT(f["rgb"].get<std::string>(), ::testing::StartsWith("data:image/jpeg;base64,/9j/"));
  EXPECT_THAT(f["depth"].get<std::string>(), ::testing::StartsWith("data:image/jpeg;base64,/9j/"));
}

}  // namespace
}  // namespace cranepick::view
