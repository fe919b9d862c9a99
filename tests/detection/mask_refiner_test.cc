// The mask refiner's own parts on inputs whose answers are known by hand: the band of points, the
// grasp centre's depth, each point's features (model/cranepick_model/refine.py is the
// reference; the whole refiner's parity with it is ParityOnFixture's, on the shipped weights),
// and the manifest's refiner section.

#include "detection/mask_refiner.h"

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

using testing::DefaultModel;

TEST(MaskRefiner, BandPointsAreTheCoarseMaskGrownByAnEllipse) {
  cv::Mat coarse(40, 50, CV_32F, cv::Scalar(-1.0f));
  coarse(cv::Rect(10, 10, 20, 10)).setTo(1.0f);  // columns 10-29, rows 10-19
  const std::vector<cv::Point> band = BandPoints(coarse, 3);
  cv::Mat whole;
  cv::dilate(coarse > 0.0f, whole, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
  ASSERT_EQ(band.size(), static_cast<std::size_t>(cv::countNonZero(whole)));
  for (const cv::Point& p : band) EXPECT_NE(whole.at<unsigned char>(p), 0) << p;
  const cv::Rect box = cv::boundingRect(band);
  EXPECT_EQ(box, cv::Rect(7, 7, 26, 16));
  // Row-major order, as numpy's nonzero.
  EXPECT_TRUE(std::is_sorted(band.begin(), band.end(), [](cv::Point a, cv::Point b) {
    return a.y < b.y || (a.y == b.y && a.x < b.x);
  }));
  // At the image's edge the band stops there; no mask, no points.
  cv::Mat corner(20, 20, CV_32F, cv::Scalar(-1.0f));
  corner.at<float>(0, 0) = 2.0f;
  cv::Mat corner_whole;
  cv::dilate(corner > 0.0f, corner_whole,
             cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  EXPECT_EQ(BandPoints(corner, 2).size(), 7u);  // OpenCV's 5x5 ellipse: a quarter of it is 3+3+1
  EXPECT_EQ(cv::countNonZero(corner_whole), 7);
  EXPECT_TRUE(BandPoints(cv::Mat(8, 8, CV_32F, cv::Scalar(-1.0f)), 3).empty());
}

TEST(MaskRefiner, CentreDepthIsTheMedianOfTheValidWindow) {
  cv::Mat depth(10, 10, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  depth.at<float>(5, 5) = 1.0f;
  depth.at<float>(4, 5) = 2.0f;
  depth.at<float>(6, 6) = 4.0f;
  EXPECT_DOUBLE_EQ(CentreDepth(depth, 5.0, 5.0, 1), 2.0);  // 1, 2, 4: odd, the middle one
  depth.at<float>(4, 4) = 0.0f;                            // not valid: ignored
  depth.at<float>(6, 4) = 3.0f;
  EXPECT_DOUBLE_EQ(CentreDepth(depth, 5.0, 5.0, 1), 2.5);  // 1, 2, 3, 4: even, the mean of two
  // (6.5, 4.5) rounds half to even, to column 6, row 4, as Python's round: rows 3-5, columns 5-7
  // hold 1 and 2 (half away from zero, column 7, row 5, would see only the 4).
  EXPECT_DOUBLE_EQ(CentreDepth(depth, 6.5, 4.5, 1), 1.5);
  EXPECT_TRUE(std::isnan(CentreDepth(depth, 0.0, 9.0, 1)));
}

/// A manifest's refiner settings for a 16 x 12 camera image, without graphs.
ModelManifest SmallManifest() {
  ModelManifest m;
  m.refine_fine_channels = 2;
  m.refine_context_channels = 1;
  m.refine_point_channels = 1 + 2 * 2 + 2 * 1 + 7;
  m.refine_band_px = 1;
  m.refine_radius_px = 10.0;
  m.refine_centre_half_px = 1;
  return m;
}

cv::Mat Maps(int channels, int h, int w, const std::function<float(int, int, int)>& value) {
  const int shape[] = {1, channels, h, w};
  cv::Mat blob(4, shape, CV_32F);
  auto* p = blob.ptr<float>();
  for (int c = 0; c < channels; ++c) {
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) p[(c * h + y) * w + x] = value(c, y, x);
    }
  }
  return blob;
}

/// The maps of a 16 x 12 camera image: fine at half size (8 x 6), channel 0 = its column, channel
/// 1 = 10 + its row; context at a quarter (4 x 3): its column.
RefineFrame SmallFrame() {
  return FrameFromBlobs(
      Maps(2, 6, 8, [](int c, int y, int x) { return static_cast<float>(c == 0 ? x : 10 + y); }),
      Maps(1, 3, 4, [](int, int, int x) { return static_cast<float>(x); }));
}

TEST(MaskRefiner, PointFeaturesFollowTheReferenceLayout) {
  const ModelManifest m = SmallManifest();
  const cv::Size camera(16, 12);
  const RefineFrame frame = SmallFrame();
  cv::Mat coarse(camera, CV_32F, cv::Scalar(-3.0f));
  coarse.at<float>(6, 9) = 1.25f;
  cv::Mat bgr(camera, CV_8UC3, cv::Scalar(0, 51, 255));
  cv::Mat depth(camera, CV_32F, cv::Scalar(1.5f));
  depth.at<float>(2, 3) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(6, 9) = 1.62f;
  const RefineGrasp grasp{8.0, 6.0, CV_PI / 2.0};  // closing along -y on the screen
  const std::vector<cv::Point> points = {{9, 6}, {3, 2}, {0, 0}};
  const cv::Mat x = PointFeatures(m, frame, points, coarse, grasp, bgr, depth);
  ASSERT_EQ(x.dims, 4);
  ASSERT_EQ(x.size[1], m.refine_point_channels);
  ASSERT_EQ(x.size[2], 3);
  const auto at = [&](int channel, int point) { return x.ptr<float>()[channel * 3 + point]; };
  // Camera pixel 9 lies at fine column (9.5) * 8 / 16 - 0.5 = 4.25, row (6.5) * 6 / 12 - 0.5 =
  // 2.75; the centre (8, 6) at 3.75, 2.75; pixel 0 at -0.25, clamped to 0.
  EXPECT_FLOAT_EQ(at(0, 0), 1.25f);                 // the coarse logit
  EXPECT_FLOAT_EQ(at(1, 0), 4.25f);                 // fine channel 0
  EXPECT_FLOAT_EQ(at(2, 0), 12.75f);                // fine channel 1
  EXPECT_FLOAT_EQ(at(3, 0), 0.5f);                  // minus the centre's 3.75
  EXPECT_NEAR(at(4, 0), 0.0f, 1e-6);                // the same row as the centre
  EXPECT_FLOAT_EQ(at(5, 0), 9.5f * 4 / 16 - 0.5f);  // context
  EXPECT_FLOAT_EQ(at(6, 0), 0.25f);                 // minus the centre's 1.625
  EXPECT_FLOAT_EQ(at(1, 2), 0.0f);                  // clamped at the border
  EXPECT_FLOAT_EQ(at(7, 0), 0.0f - 0.5f);           // B
  EXPECT_FLOAT_EQ(at(8, 0), 0.2f - 0.5f);           // G
  EXPECT_FLOAT_EQ(at(9, 0), 1.0f - 0.5f);           // R
  // Depth: the centre's window median is 1.5 m; 1.62 m is 1.2 dm farther; a hole is 0, no depth.
  EXPECT_NEAR(at(10, 0), 1.2f, 1e-5);
  EXPECT_FLOAT_EQ(at(11, 0), 1.0f);
  EXPECT_FLOAT_EQ(at(10, 1), 0.0f);
  EXPECT_FLOAT_EQ(at(11, 1), 0.0f);
  // Across and along a grasp at 90°: dx = 1, dy = 0 is along it; (3, 2): dx = -5, dy = -4.
  EXPECT_NEAR(at(12, 0), 0.0f, 1e-6);
  EXPECT_NEAR(at(13, 0), 0.1f, 1e-6);
  EXPECT_NEAR(at(12, 1), 0.4f, 1e-6);
  EXPECT_NEAR(at(13, 1), 0.5f, 1e-6);
}

TEST(MaskRefiner, ForegroundPointsAreTheUncertainPixels) {
  cv::Mat coarse = (cv::Mat_<float>(2, 3) << -5.0f, -3.9f, 0.0f, 3.9f, 4.0f, 7.0f);
  const std::vector<cv::Point> points = ForegroundPoints(coarse, 4.0);
  ASSERT_EQ(points.size(), 3u);
  EXPECT_EQ(points[0], cv::Point(1, 0));
  EXPECT_EQ(points[1], cv::Point(2, 0));
  EXPECT_EQ(points[2], cv::Point(0, 1));
}

TEST(MaskRefiner, ForegroundFeaturesFollowTheReferenceLayout) {
  ModelManifest m = SmallManifest();
  m.refine_fg_point_channels = 1 + 2 + 1 + 5;
  m.refine_depth_min_m = 1.0;
  m.refine_depth_max_m = 2.0;
  const cv::Size camera(16, 12);
  const RefineFrame frame = SmallFrame();
  cv::Mat coarse(camera, CV_32F, cv::Scalar(-3.0f));
  coarse.at<float>(6, 9) = 1.25f;
  const cv::Mat bgr(camera, CV_8UC3, cv::Scalar(0, 51, 255));
  cv::Mat depth(camera, CV_32F, cv::Scalar(1.5f));
  depth.at<float>(2, 3) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(6, 9) = 2.5f;
  const std::vector<cv::Point> points = {{9, 6}, {3, 2}};
  const cv::Mat x = ForegroundFeatures(m, frame, points, coarse, bgr, depth);
  ASSERT_EQ(x.dims, 4);
  ASSERT_EQ(x.size[1], m.refine_fg_point_channels);
  ASSERT_EQ(x.size[2], 2);
  const auto at = [&](int channel, int point) { return x.ptr<float>()[channel * 2 + point]; };
  EXPECT_FLOAT_EQ(at(0, 0), 1.25f);                 // the coarse logit
  EXPECT_FLOAT_EQ(at(1, 0), 4.25f);                 // fine channel 0 (as PointFeatures reads it)
  EXPECT_FLOAT_EQ(at(2, 0), 12.75f);                // fine channel 1
  EXPECT_FLOAT_EQ(at(3, 0), 9.5f * 4 / 16 - 0.5f);  // context, no centre differences
  EXPECT_FLOAT_EQ(at(4, 0), 0.0f - 0.5f);           // B
  EXPECT_FLOAT_EQ(at(6, 0), 1.0f - 0.5f);           // R
  EXPECT_FLOAT_EQ(at(7, 0), 1.0f);                  // 2.5 m clipped to the far end
  EXPECT_FLOAT_EQ(at(8, 0), 1.0f);                  // has depth
  EXPECT_FLOAT_EQ(at(7, 1), 1.0f);                  // a hole reads as far ...
  EXPECT_FLOAT_EQ(at(8, 1), 0.0f);                  // ... with no depth
  cv::Mat d2 = depth.clone();
  d2.at<float>(6, 9) = 1.25f;
  EXPECT_FLOAT_EQ(ForegroundFeatures(m, frame, {{9, 6}}, coarse, bgr, d2).ptr<float>()[7], 0.25f);
}

/// ManifestError of the shipped manifest with its refiner section edited by `edit`.
std::string RefinerError(const std::function<void(nlohmann::json&)>& edit) {
  return testing::ManifestError([&](nlohmann::json& m) { edit(m["refiner"]); });
}

TEST(MaskRefiner, TheManifestSectionIsCheckedAgainstTheModel) {
  const ModelManifest shipped = LoadManifest(DefaultModel() / "manifest.json");
  ASSERT_TRUE(shipped.refiner) << "the shipped weights refine their masks";
  EXPECT_EQ(shipped.refine_point_channels,
            1 + 2 * shipped.refine_fine_channels + 2 * shipped.refine_context_channels + 7);
  EXPECT_EQ(
      RefinerError([](nlohmann::json& r) { r["points"]["inputs"]["point_features"][1] = 71; }),
      "weights/x/manifest.json: refiner.points.inputs.point_features: must be (1, 72, -1, "
      "1): 1 + 2 fine + 2 context + 7 channels, any number of points");
  EXPECT_EQ(
      RefinerError([](nlohmann::json& r) { r["features"]["inputs"]["seg_features"][1] = 64; }),
      "weights/x/manifest.json: refiner.features.inputs.seg_features: must be (1, 128, 72, "
      "96): the trunk's seg_features");
  EXPECT_EQ(RefinerError([](nlohmann::json& r) { r["depth_max_m"] = 0.5; }),
            "weights/x/manifest.json: refiner.depth_max_m: must exceed refiner.depth_min_m");
  EXPECT_EQ(RefinerError([](nlohmann::json& r) { r.erase("band_px"); }),
            "weights/x/manifest.json: refiner.band_px: missing");
  EXPECT_EQ(RefinerError([](nlohmann::json& r) { r["features"]["outputs"] = {"fine"}; }),
            "weights/x/manifest.json: refiner.features.outputs: lacks 'context'");
}

TEST(MaskRefiner, TheForegroundHeadIsCheckedAgainstTheMaps) {
  const ModelManifest shipped = LoadManifest(DefaultModel() / "manifest.json");
  const int kf = 1 + shipped.refine_fine_channels + shipped.refine_context_channels + 5;
  const auto with_head = [kf](const std::function<void(nlohmann::json&)>& edit) {
    return [kf, edit](nlohmann::json& r) {
      r["foreground"] = {{"file", "refine_foreground.onnx"},
                         {"inputs", {{"point_features", {1, kf, -1, 1}}}},
                         {"outputs", {"logit_delta"}},
                         {"max_abs_logit", 4.0}};
      edit(r["foreground"]);
    };
  };
  EXPECT_EQ(
      RefinerError(with_head([](nlohmann::json& f) { f["inputs"]["point_features"][1] = 36; })),
      "weights/x/manifest.json: refiner.foreground.inputs.point_features: must be (1, " +
          std::to_string(kf) +
          ", -1, 1): 1 + fine + context + 5 channels, any number of "
          "points");
  EXPECT_EQ(RefinerError(with_head([](nlohmann::json& f) { f["max_abs_logit"] = 0.0; })),
            "weights/x/manifest.json: refiner.foreground.max_abs_logit: 0 is outside [1e-06, "
            "1000]");
  EXPECT_EQ(RefinerError(with_head([](nlohmann::json& f) { f.erase("file"); })),
            "weights/x/manifest.json: refiner.foreground.file: missing");
  EXPECT_EQ(RefinerError([](nlohmann::json& r) { r["foreground"] = 3; }),
            "weights/x/manifest.json: refiner.foreground: must be an object");
}

}  // namespace
}  // namespace cranepick::detection
