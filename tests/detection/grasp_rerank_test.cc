// The grasp re-ranking's features on a drawn depth whose answers are worked out by hand
// (model/cranepick_model/rerank.py is the reference; test_rerank.py checks it on the same
// drawing), and the manifest's rerank section refused by key.

#include "detection/grasp_rerank.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

ModelManifest RerankManifest() {
  ModelManifest m;
  m.rerank = true;
  m.rerank_jaw_offsets = {0.1, 0.2, 0.35, 0.5};
  m.rerank_along = {-0.5, 0.0, 0.5};
  m.rerank_window_half_px = 2;
  m.rerank_clip_m = 0.1;
  m.rerank_weights = {1.0, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0};
  m.rerank_bias = 0.125;
  return m;
}

/// Ground at 2.0 m; the log, rows 40-60, at 1.8 m; a neighbour below it, rows 62 on, at 1.75 m.
cv::Mat Drawn() {
  cv::Mat depth(120, 100, CV_32F, cv::Scalar(2.0f));
  depth.rowRange(40, 61).setTo(1.8f);
  depth.rowRange(62, 120).setTo(1.75f);
  return depth;
}

TEST(GraspRerank, TheJawsBesideTheLogReadTheDepthThere) {
  const ModelManifest m = RerankManifest();
  // Closing along -y on the screen (theta 90°): the jaws lie 15 + k 30 px above and below.
  const camera::GraspRectangle rect{50.0, 50.0, 30.0, 10.0, CV_PI / 2.0};
  const std::vector<double> f = RerankFeatures(m, rect, 0.75, Drawn());
  ASSERT_EQ(f.size(), 10u);
  EXPECT_DOUBLE_EQ(f[0], 0.75);
  for (int k = 0; k < 4; ++k) {
    // above: ground, 0.2 m below the top, clipped to 0.1 -> 1; below: the neighbour, 0.05 m
    // above the top -> -0.5. The smaller first.
    EXPECT_NEAR(f[1 + 2 * k], -0.5, 1e-6) << "offset " << k;
    EXPECT_NEAR(f[2 + 2 * k], 1.0, 1e-6) << "offset " << k;
  }
  EXPECT_EQ(f[9], 0.0);
  EXPECT_NEAR(RerankScore(m, rect, 0.75, Drawn()), 0.125 + 0.75 - 0.25 + 0.25, 1e-6);
}

TEST(GraspRerank, NoDepthAtTheCentreReadsZeroBesideIt) {
  const ModelManifest m = RerankManifest();
  cv::Mat depth = Drawn();
  depth(cv::Rect(45, 45, 11, 11)).setTo(std::numeric_limits<float>::quiet_NaN());
  const std::vector<double> f =
      RerankFeatures(m, {50.0, 50.0, 30.0, 10.0, CV_PI / 2.0}, 0.5, depth);
  for (int i = 1; i < 9; ++i) EXPECT_EQ(f[static_cast<std::size_t>(i)], 0.0) << i;
  EXPECT_EQ(f[9], 1.0);
  // A jaw beyond the image reads no depth: that side is 0 (theta 0: jaws left and right).
  const std::vector<double> edge = RerankFeatures(m, {5.0, 50.0, 30.0, 10.0, 0.0}, 0.5, Drawn());
  EXPECT_NEAR(edge[1], 0.0, 1e-6);  // min(left: none -> 0, right: the log itself -> 0)
}

/// ManifestError of the shipped manifest with a rerank section, edited by `edit`.
std::string RerankError(const std::function<void(nlohmann::json&)>& edit) {
  return testing::ManifestError([&](nlohmann::json& m) {
    m["rerank"] = {
        {"features",
         {{"jaw_offsets", {0.1, 0.2}}, {"along", {0.0}}, {"window_half_px", 2}, {"clip_m", 0.1}}},
        {"weights", {1.0, 0.0, 0.0, 0.0, 0.0, 0.0}},
        {"bias", 0.0}};
    edit(m["rerank"]);
  });
}

TEST(GraspRerank, TheManifestSectionIsCheckedByKey) {
  EXPECT_EQ(RerankError([](nlohmann::json& r) {
              r["weights"] = {1.0, 2.0};
            }),
            "weights/x/manifest.json: rerank.weights: must be a list of 6 numbers, got [1.0,2.0]");
  EXPECT_EQ(RerankError([](nlohmann::json& r) { r["features"]["clip_m"] = 0.0; }),
            "weights/x/manifest.json: rerank.features.clip_m: 0 is outside [1e-06, 10]");
  EXPECT_EQ(RerankError(
                [](nlohmann::json& r) { r["features"]["jaw_offsets"] = nlohmann::json::array(); }),
            "weights/x/manifest.json: rerank.features.jaw_offsets: needs an offset");
  EXPECT_EQ(RerankError([](nlohmann::json& r) { r.erase("bias"); }),
            "weights/x/manifest.json: rerank.bias: missing");
  EXPECT_EQ(RerankError([](nlohmann::json&) {}), "(accepted)");
}

}  // namespace
}  // namespace cranepick::detection
