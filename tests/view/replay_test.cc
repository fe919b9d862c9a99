// crane-view --replay: graspd's own record writer (service::ReplyJson, what `graspd --record`
// writes) read back by crane-view, and a record folder played into the model.

#include "view/replay.h"

#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/angles.h"
#include "common/config.h"
#include "common/temp_dir.h"
#include "service/reply_print.h"
#include "tests/test_support.h"

namespace cranepick::view {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

messaging::DetectReply Recorded(std::int64_t seq) {
  messaging::DetectReply reply;
  reply.seq = seq;
  reply.status = messaging::DetectStatus::kOk;
  reply.model_id = "default";
  reply.frame_id = "zed-ceiling";
  reply.frame_stamp_s = 1000.0 + static_cast<double>(seq);
  reply.timing.pipeline.total_ms = 123.0;
  detection::Candidate c;
  c.rect = {320.0, 240.0, 60.0, 20.0, Radians(75.0)};
  c.score = 0.8f;
  c.passed = false;
  c.rejection = "slips";
  c.p_WG = Eigen::Vector3d(1.2, 0.1, 0.05);
  c.yaw_W = Radians(-20.0);
  reply.candidates = {c, c};
  return reply;
}

void Write(const std::filesystem::path& dir, int n) {
  char name[32];
  std::snprintf(name, sizeof name, "request-%06d", n);
  std::ofstream(dir / (std::string(name) + ".json")) << service::ReplyJson(Recorded(n)).dump(1);
  cv::imwrite((dir / (std::string(name) + ".png")).string(),
              cv::Mat(48, 64, CV_8UC3, cv::Scalar(0, 0, 255)));
}

TEST(Replay, ReadsWhatGraspdRecords) {
  const TempDir dir("view-replay");
  Write(dir.path(), 1);
  const messaging::DetectReply back = ReadRecordedReply(dir.path() / "request-000001.json");
  const messaging::DetectReply original = Recorded(1);
  EXPECT_EQ(back.seq, 1);
  EXPECT_EQ(back.status, messaging::DetectStatus::kOk);
  EXPECT_EQ(back.frame_id, "zed-ceiling");
  EXPECT_DOUBLE_EQ(back.frame_stamp_s, original.frame_stamp_s);
  ASSERT_EQ(back.candidates.size(), 2u);
  EXPECT_NEAR(back.candidates[0].rect.theta, original.candidates[0].rect.theta, 1e-12);
  EXPECT_NEAR(back.candidates[0].rect.w, 60.0, 1e-12);
  EXPECT_EQ(back.candidates[0].rejection, "slips");
  EXPECT_FALSE(back.candidates[0].passed);
  EXPECT_NEAR(back.candidates[0].yaw_W, Radians(-20.0), 1e-12);
  EXPECT_NEAR(back.timing.pipeline.total_ms, 123.0, 1e-12);
}

TEST(Replay, ABadRecordIsNamed) {
  const TempDir dir("view-replay");
  std::ofstream(dir.path() / "request-000001.json") << R"({"seq": 1, "status": "MAYBE"})";
  try {
    (void)ReadRecordedReply(dir.path() / "request-000001.json");
    ADD_FAILURE() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("request-000001.json"));
  }
  ViewSettings settings;
  ViewModel model(settings);
  EXPECT_THROW(Replay(dir.path(), model, 10ms), std::runtime_error);
  const TempDir empty("view-replay-empty");
  try {
    Replay replay(empty.path(), model, 10ms);
    ADD_FAILURE() << "an empty folder replayed";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("holds no graspd records"));
  }
}

TEST(Replay, PlaysTheRecordsIntoTheModelInOrderAndAgain) {
  const TempDir dir("view-replay");
  for (int n = 1; n <= 3; ++n) Write(dir.path(), n);
  ViewSettings settings;
  ViewModel model(settings);
  std::vector<std::int64_t> seen;
  {
    Replay replay(dir.path(), model, 20ms);
    EXPECT_EQ(replay.records(), 3u);
    ASSERT_TRUE(cranepick::testing::WaitFor(
        [&] {
          const nlohmann::json state = nlohmann::json::parse(*model.StateJson());
          const std::int64_t seq =
              state["detection"].is_null() ? 0 : state["detection"]["seq"].get<std::int64_t>();
          if (seq != 0 && (seen.empty() || seen.back() != seq)) seen.push_back(seq);
          return seen.size() >= 5;
        },
        10s));
  }
  ASSERT_GE(seen.size(), 5u);
  EXPECT_EQ(seen[0], 1);
  EXPECT_EQ(seen[1], 2);
  EXPECT_EQ(seen[2], 3);
  EXPECT_EQ(seen[3], 1) << "it did not start again after the last";
  const nlohmann::json frame = nlohmann::json::parse(*model.FrameJson());
  EXPECT_TRUE(frame["depth"].is_null()) << "a record has no depth";
  EXPECT_THAT(frame["frame_id"].get<std::string>(), HasSubstr("replay request-"));
}

}  // namespace
}  // namespace cranepick::view
