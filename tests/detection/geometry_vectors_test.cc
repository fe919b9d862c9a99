// Anchors, box decoding, NMS and RoIAlign against the Python reference and the PyTorch ops
// (vectors from tests/data/detection/make_vectors.py).

#include <gtest/gtest.h>

#include "detection/anchors.h"
#include "detection/boxes.h"
#include "detection/roi_align.h"
#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

using testing::Boxes;
using testing::Floats;
using testing::ReadJson;
using testing::RepoFile;

const nlohmann::json& Vectors() {
  static const nlohmann::json v = ReadJson(RepoFile("tests/data/detection/vectors.json"));
  return v;
}

void ExpectBoxesNear(const std::vector<Box>& got, const std::vector<Box>& want, float tol) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i].x1, want[i].x1, tol) << "box " << i;
    EXPECT_NEAR(got[i].y1, want[i].y1, tol) << "box " << i;
    EXPECT_NEAR(got[i].x2, want[i].x2, tol) << "box " << i;
    EXPECT_NEAR(got[i].y2, want[i].y2, tol) << "box " << i;
  }
}

TEST(Anchors, GridMatchesThePythonAnchorGenerator) {
  for (const auto& c : Vectors().at("anchors")) {
    const std::vector<Box> cell = Boxes(c.at("cell_anchors"));
    const std::vector<Box> grid = GridAnchors(cell, c.at("stride").get<int>(),
                                              c.at("height").get<int>(), c.at("width").get<int>());
    ExpectBoxesNear(grid, Boxes(c.at("grid")), 0.0f);
  }
}

TEST(Boxes, DecodeAndClipMatchTheBoxCoder) {
  for (const auto& c : Vectors().at("decode")) {
    const std::vector<float> w = Floats(c.at("weights"));
    const BoxCoding coding{{w[0], w[1], w[2], w[3]}, c.at("delta_clamp").get<float>()};
    const std::vector<Box> reference = Boxes(c.at("reference"));
    const std::vector<float> deltas = Floats(c.at("deltas"));
    std::vector<Box> decoded;
    std::vector<Box> clipped;
    for (std::size_t i = 0; i < reference.size(); ++i) {
      decoded.push_back(DecodeBox(&deltas[4 * i], reference[i], coding));
      clipped.push_back(
          ClipBox(decoded.back(), c.at("clipped_h").get<float>(), c.at("clipped_w").get<float>()));
    }
    ExpectBoxesNear(decoded, Boxes(c.at("decoded")), 1e-3f);
    ExpectBoxesNear(clipped, Boxes(c.at("clipped")), 1e-3f);
  }
}

TEST(Boxes, NmsKeepsWhatTorchvisionKeeps) {
  for (const auto& c : Vectors().at("nms")) {
    const std::vector<Box> boxes = Boxes(c.at("boxes"));
    const std::vector<float> scores = Floats(c.at("scores"));
    const auto iou = c.at("iou").get<float>();
    EXPECT_EQ(Nms(boxes, scores, iou), c.at("keep").get<std::vector<int>>()) << "iou " << iou;
    EXPECT_EQ(BatchedNms(boxes, scores, c.at("labels").get<std::vector<int>>(), iou),
              c.at("batched_keep").get<std::vector<int>>())
        << "iou " << iou;
  }
}

TEST(Boxes, NmsSuppressesOnlyAboveTheThreshold) {
  const std::vector<Box> boxes = {{0, 0, 10, 10}, {0, 0, 10, 5}, {20, 20, 30, 30}};
  const std::vector<float> scores = {0.5f, 0.9f, 0.1f};
  // IoU of the first two is exactly 0.5: kept at threshold 0.5, suppressed below it.
  EXPECT_EQ(Nms(boxes, scores, 0.5f), (std::vector<int>{1, 0, 2}));
  EXPECT_EQ(Nms(boxes, scores, 0.49f), (std::vector<int>{1, 2}));
  EXPECT_EQ(BatchedNms(boxes, scores, {1, 2, 1}, 0.1f), (std::vector<int>{1, 0, 2}));
  EXPECT_TRUE(Nms({}, {}, 0.5f).empty());
}

TEST(Boxes, TopKTakesTheLargestFirst) {
  const std::vector<float> v = {0.1f, 3.0f, -2.0f, 3.0f, 1.0f};
  EXPECT_EQ(TopK(v.data(), 5, 3), (std::vector<int>{1, 3, 4}));
  EXPECT_EQ(TopK(v.data(), 5, 9).size(), 5u);
}

TEST(RoiAlign, MatchesTorchvisionOnRandomFeatures) {
  for (const auto& c : Vectors().at("roi_align")) {
    const int ch = c.at("channels").get<int>();
    const int h = c.at("height").get<int>();
    const int w = c.at("width").get<int>();
    const int s = c.at("output_size").get<int>();
    const std::vector<float> data = Floats(c.at("features"));
    const int sizes[4] = {1, ch, h, w};
    const cv::Mat features(4, sizes, CV_32F, const_cast<float*>(data.data()));
    const std::vector<Box> boxes = Boxes(c.at("boxes"));
    const std::vector<float> want = Floats(c.at("pooled"));
    const RoiAlignParams params{s, c.at("sampling_ratio").get<int>(), true};
    const float scale = 1.0f / c.at("stride").get<float>();
    std::vector<float> got(static_cast<std::size_t>(ch) * s * s);
    for (std::size_t b = 0; b < boxes.size(); ++b) {
      RoiAlign(features, boxes[b], scale, params, got.data());
      for (std::size_t k = 0; k < got.size(); ++k) {
        ASSERT_NEAR(got[k], want[b * got.size() + k], 1e-5f)
            << "box " << b << " element " << k << " sampling ratio " << params.sampling_ratio;
      }
    }
  }
}

TEST(RoiAlign, LevelAssignmentMatchesRoiLevels) {
  const auto& c = Vectors().at("roi_levels");
  const std::vector<int> levels = c.at("levels").get<std::vector<int>>();
  const std::vector<Box> boxes = Boxes(c.at("boxes"));
  const std::vector<int> want = c.at("level").get<std::vector<int>>();
  ASSERT_EQ(boxes.size(), want.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    EXPECT_EQ(RoiLevel(boxes[i], levels, c.at("canonical_scale").get<float>(),
                       c.at("canonical_level").get<int>()),
              want[i])
        << "box " << i;
  }
}

TEST(RoiAlign, MultiLevelPoolsEachBoxOnItsLevel) {
  // Constant maps with the level's number: each pooled RoI reads its level back.
  std::map<int, cv::Mat> features;
  const std::map<int, int> strides = {{2, 4}, {3, 8}, {4, 16}, {5, 32}};
  for (const auto& [level, stride] : strides) {
    const int sizes[4] = {1, 2, 288 / stride, 384 / stride};
    features[level] = cv::Mat(4, sizes, CV_32F, cv::Scalar(level));
  }
  const std::vector<Box> boxes = {{10, 10, 30, 30}, {0, 0, 120, 120}, {50, 50, 300, 280}};
  const cv::Mat pooled =
      MultiLevelRoiAlign(features, strides, boxes, {2, 3, 4, 5}, 224.0f, 4, {7, 2, true});
  ASSERT_EQ(pooled.size[0], 3);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const int level = RoiLevel(boxes[i], {2, 3, 4, 5}, 224.0f, 4);
    EXPECT_FLOAT_EQ(pooled.ptr<float>()[i * 2 * 49 + 24], static_cast<float>(level)) << "box " << i;
  }
  EXPECT_EQ(RoiLevel(boxes[0], {2, 3, 4, 5}, 224.0f, 4), 2);
  EXPECT_EQ(RoiLevel(boxes[2], {2, 3, 4, 5}, 224.0f, 4), 4);
}

}  // namespace
}  // namespace cranepick::detection
