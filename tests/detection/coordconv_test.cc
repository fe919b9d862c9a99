// Depth-aware CoordConv against the vectors the Python tests use
// (tests/data/coordconv_vectors.json).

#include "detection/coordconv.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

using testing::ReadJson;
using testing::RepoFile;

const nlohmann::json& Vectors() {
  static const nlohmann::json v = ReadJson(RepoFile("tests/data/coordconv_vectors.json"));
  return v;
}

cv::Mat DepthOf(const nlohmann::json& rows) {
  cv::Mat depth(static_cast<int>(rows.size()), static_cast<int>(rows.at(0).size()), CV_32F);
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      const nlohmann::json& v = rows.at(r).at(c);
      depth.at<float>(r, c) = v.is_null() ? std::nanf("") : v.get<float>();
    }
  }
  return depth;
}

TEST(CoordConv, VariantsHaveThePythonChannelCounts) {
  for (const auto& [variant, channels] : Vectors().at("variants").items()) {
    EXPECT_EQ(CoordConvChannels(variant), channels.get<int>()) << variant;
  }
  EXPECT_EQ(CoordConvChannels("rel+f25d"), -1);
}

TEST(CoordConv, FeatureDepthAndMapsMatchTheSharedVectors) {
  const double tol = 1e-5;
  ASSERT_FALSE(Vectors().at("cases").empty());
  for (const auto& c : Vectors().at("cases")) {
    const std::string name = c.at("name").get<std::string>();
    CoordConvParams p;
    p.stride = c.at("stride").get<int>();
    p.radius_px = c.at("radius_px").get<double>();
    p.alpha = c.at("alpha").get<double>();
    p.beta = c.at("beta").get<double>();
    p.depth_min_m = c.at("depth_min_m").get<double>();
    p.depth_max_m = c.at("depth_max_m").get<double>();
    p.focal_px = c.at("focal_px").get<double>();
    const cv::Mat feat =
        FeatureDepth(DepthOf(c.at("depth_m")), p.stride, p.depth_min_m, p.depth_max_m);
    const nlohmann::json& want_feat = c.at("feature_depth");
    ASSERT_EQ(feat.rows, static_cast<int>(want_feat.size())) << name;
    ASSERT_EQ(feat.cols, static_cast<int>(want_feat.at(0).size())) << name;
    for (int i = 0; i < feat.rows; ++i) {
      for (int j = 0; j < feat.cols; ++j) {
        ASSERT_NEAR(feat.at<float>(i, j), want_feat.at(i).at(j).get<double>(), tol)
            << name << " cell " << i << "," << j;
      }
    }
    const cv::Point2d point(c.at("point_xy").at(0).get<double>(),
                            c.at("point_xy").at(1).get<double>());
    for (const auto& [variant, want] : c.at("maps").items()) {
      p.variant = variant;
      const cv::Mat maps = CoordConvMaps(feat, point, p);
      ASSERT_EQ(maps.dims, 4);
      ASSERT_EQ(maps.size[1], static_cast<int>(want.size())) << name << " " << variant;
      const auto* m = maps.ptr<float>();
      std::size_t at = 0;
      for (const auto& channel : want) {
        for (const auto& row : channel) {
          for (const auto& v : row) {
            ASSERT_NEAR(m[at], v.get<double>(), tol) << name << " " << variant << " element " << at;
            ++at;
          }
        }
      }
      EXPECT_EQ(at, maps.total()) << name << " " << variant;
    }
  }
}

TEST(CoordConv, AxisMapsMatchTheSharedVectors) {
  for (const auto& c : Vectors().at("cases")) {
    const std::string name = c.at("name").get<std::string>();
    const nlohmann::json& want = c.at("axis_maps");
    const cv::Size grid(static_cast<int>(want.at(0).at(0).size()),
                        static_cast<int>(want.at(0).size()));
    const cv::Point2d point(c.at("point_xy").at(0).get<double>(),
                            c.at("point_xy").at(1).get<double>());
    const cv::Mat maps = AxisMaps(grid, point, c.at("axis_theta_deg").get<double>() * CV_PI / 180.0,
                                  c.at("stride").get<int>(), c.at("radius_px").get<double>());
    ASSERT_EQ(maps.size[1], kAxisChannels);
    const auto* m = maps.ptr<float>();
    std::size_t at = 0;
    for (const auto& channel : want) {
      for (const auto& row : channel) {
        for (const auto& v : row) {
          ASSERT_NEAR(m[at], v.get<double>(), 1e-5) << name << " element " << at;
          ++at;
        }
      }
    }
    EXPECT_EQ(at, maps.total()) << name;
  }
}

TEST(CoordConv, ConcatChannelsKeepsTheOrder) {
  const cv::Mat first = AxisMaps({3, 2}, {1.5, 1.5}, 0.0, 4, 8.0);
  const cv::Mat second = AxisMaps({3, 2}, {1.5, 1.5}, CV_PI / 2, 4, 8.0);
  const cv::Mat joined = ConcatChannels(first, second);
  ASSERT_EQ(joined.size[1], 4);
  const auto* j = joined.ptr<float>();
  for (std::size_t k = 0; k < first.total(); ++k) EXPECT_EQ(j[k], first.ptr<float>()[k]);
  for (std::size_t k = 0; k < second.total(); ++k)
    EXPECT_EQ(j[first.total() + k], second.ptr<float>()[k]);
  EXPECT_THROW(ConcatChannels(first, AxisMaps({4, 2}, {0, 0}, 0.0, 4, 8.0)), std::invalid_argument);
  EXPECT_THROW(AxisMaps({0, 2}, {0, 0}, 0.0, 4, 8.0), std::invalid_argument);
}

TEST(CoordConv, RefusesBadInput) {
  EXPECT_THROW(FeatureDepth(cv::Mat(10, 12, CV_32F, cv::Scalar(1)), 4, 0.5, 2.0),
               std::invalid_argument);
  EXPECT_THROW(FeatureDepth(cv::Mat(8, 8, CV_64F, cv::Scalar(1)), 4, 0.5, 2.0),
               std::invalid_argument);
  CoordConvParams p;
  p.variant = "polar";
  EXPECT_THROW(CoordConvMaps(cv::Mat(2, 2, CV_32F, cv::Scalar(0.5)), {1, 1}, p),
               std::invalid_argument);
}

}  // namespace
}  // namespace cranepick::detection
