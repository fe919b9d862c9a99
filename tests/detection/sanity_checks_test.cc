// The sanity checks and the 3-D step on hand-made masks and a synthetic log under the ceiling
// camera (straight down from 1.7 m, image right along W −y, image down along W −x).

#include "detection/sanity_checks.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace cranepick::detection {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kCameraHeightM = 1.7;

cv::Mat RectMask(cv::Size size, const cv::Rect& rect) {
  cv::Mat mask(size, CV_8U, cv::Scalar(0));
  mask(rect).setTo(255);
  return mask;
}

TEST(SanityChecks, CountsConnectedPiecesIgnoringSpecks) {
  const cv::Size size(80, 60);
  cv::Mat mask = RectMask(size, {10, 10, 30, 10});
  EXPECT_EQ(CountPieces(mask, 0.05), 1);
  mask(cv::Rect(60, 40, 2, 2)).setTo(255);  // a 4-pixel speck: 1.3 % of the log
  EXPECT_EQ(CountPieces(mask, 0.05), 1);
  EXPECT_EQ(CountPieces(mask, 0.0), 2);
  mask(cv::Rect(50, 30, 20, 8)).setTo(255);  // a second real piece
  EXPECT_EQ(CountPieces(mask, 0.05), 2);
  // Diagonal neighbours are connected (8-connectivity).
  cv::Mat diagonal(size, CV_8U, cv::Scalar(0));
  for (int i = 0; i < 20; ++i) diagonal.at<unsigned char>(10 + i, 10 + i) = 255;
  EXPECT_EQ(CountPieces(diagonal, 0.05), 1);
  EXPECT_EQ(CountPieces(cv::Mat(size, CV_8U, cv::Scalar(0)), 0.05), 0);
}

TEST(SanityChecks, ChordReachesTheMaskEdges) {
  // Columns 100..139 span [99.5, 139.5]; from x = 119.5 both edges are 20 px away.
  const cv::Mat mask = RectMask({200, 100}, {100, 50, 40, 20});
  const auto along = ChordThrough(mask, {119.5, 60.0}, {1.0, 0.0});
  ASSERT_TRUE(along.has_value());
  EXPECT_NEAR(along->minus_px, 20.0, 0.25);
  EXPECT_NEAR(along->plus_px, 20.0, 0.25);
  const auto off_centre = ChordThrough(mask, {104.5, 60.0}, {-2.0, 0.0});  // dir need not be unit
  ASSERT_TRUE(off_centre.has_value());
  EXPECT_NEAR(off_centre->plus_px, 5.0, 0.25);
  EXPECT_NEAR(off_centre->minus_px, 35.0, 0.25);
  const auto across = ChordThrough(mask, {119.5, 59.5}, {0.0, -1.0});
  ASSERT_TRUE(across.has_value());
  EXPECT_NEAR(across->Length(), 20.0, 0.5);
  EXPECT_FALSE(ChordThrough(mask, {20.0, 20.0}, {1.0, 0.0}).has_value());
}

TEST(SanityChecks, CentroidAndAxisOfARotatedLog) {
  cv::Mat mask(200, 300, CV_8U, cv::Scalar(0));
  // A 160 x 20 px bar turned 30° (clockwise on screen in OpenCV's y-down angle).
  const cv::RotatedRect bar({150.0f, 100.0f}, {160.0f, 20.0f}, 30.0f);
  cv::Point2f corners[4];
  bar.points(corners);
  std::vector<cv::Point> polygon;
  for (const cv::Point2f& c : corners) polygon.emplace_back(cv::Point(cvRound(c.x), cvRound(c.y)));
  cv::fillConvexPoly(mask, polygon, 255);
  const auto centroid = MaskCentroid(mask);
  ASSERT_TRUE(centroid.has_value());
  EXPECT_NEAR(centroid->x, 150.0, 0.5);
  EXPECT_NEAR(centroid->y, 100.0, 0.5);
  const cv::Point2d axis = MaskAxis(mask);
  EXPECT_NEAR(std::abs(axis.dot({std::cos(kPi / 6), std::sin(kPi / 6)})), 1.0, 1e-3);
  EXPECT_FALSE(MaskCentroid(cv::Mat(10, 10, CV_8U, cv::Scalar(0))).has_value());
}

/// The ceiling camera over a floor at 1.7 m and a log of radius `r` lying on it along image x
/// (W y), its axis under image row `axis_row`, from column `col0` to `col1`; the log's mask.
struct LogScene {
  RgbdFrame frame;
  cv::Mat mask;
};

LogScene MakeLogScene(double radius_m, double axis_row, int col0, int col1) {
  LogScene s;
  RgbdFrame& f = s.frame;
  f.intrinsics = {530.0, 530.0, 319.5, 239.5, 640, 480};
  f.X_WC = Eigen::Isometry3d::Identity();
  f.X_WC.linear() << 0, -1, 0, -1, 0, 0, 0, 0, -1;
  f.X_WC.translation() = Eigen::Vector3d(1.22, 0.0, kCameraHeightM);
  f.bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 100, 110));
  f.depth = cv::Mat(480, 640, CV_32F, cv::Scalar(kCameraHeightM));
  s.mask = cv::Mat(480, 640, CV_8U, cv::Scalar(0));
  // Axis at y_C = y_a, depth z_a; ray (a·t, t): nearest root of (a t − y_a)² + (t − z_a)² = r².
  const double z_axis = kCameraHeightM - radius_m;
  const double y_axis = (axis_row - f.intrinsics.cy) / f.intrinsics.fy * z_axis;
  for (int row = 0; row < 480; ++row) {
    const double a = (row - f.intrinsics.cy) / f.intrinsics.fy;
    const double qa = a * a + 1.0;
    const double qb = -2.0 * (a * y_axis + z_axis);
    const double qc = y_axis * y_axis + z_axis * z_axis - radius_m * radius_m;
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc < 0.0) continue;
    const auto z = static_cast<float>((-qb - std::sqrt(disc)) / (2.0 * qa));
    for (int col = col0; col <= col1; ++col) {
      f.depth.at<float>(row, col) = z;
      s.mask.at<unsigned char>(row, col) = 255;
    }
  }
  return s;
}

/// Closing across the log: up on screen (theta 90°), at column `col` on the axis row.
GraspRectangle AcrossTheLog(double col, double axis_row) {
  return {col, axis_row, 30.0, 10.0, kPi / 2};
}

TEST(SanityChecks, CylinderGivesDiameterOpeningAndPoseInW) {
  const double r = 0.04;
  const LogScene s = MakeLogScene(r, 239.5, 200, 440);
  PipelineSettings settings;  // margin 2 cm each side
  const GraspAnalysis a = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true);
  EXPECT_TRUE(a.passed) << a.rejection;
  EXPECT_TRUE(a.checks.single_piece);
  EXPECT_TRUE(a.checks.landing_zones_free);
  // One pixel is about 3 mm at the axis depth: the silhouette is known to half a pixel a side.
  EXPECT_NEAR(a.diameter_m, 2 * r, 0.004);
  EXPECT_NEAR(a.opening_m, 2 * r + 2 * settings.safety_margin_m, 0.004);
  EXPECT_DOUBLE_EQ(a.checks.opening_m, a.opening_m);
  EXPECT_GT(a.checks.opening_px, 2 * r / (kCameraHeightM / 530.0));
  // Grasp centre: on the log's surface under pixel (260, 239.5): W y = +(319.5 − 260)·z/fx.
  const double z = kCameraHeightM - a.p_WG.z();
  EXPECT_NEAR(a.p_WG.x(), 1.22, 1e-9);
  EXPECT_NEAR(a.p_WG.y(), (319.5 - 260.0) * z / 530.0, 1e-9);
  EXPECT_GT(a.p_WG.z(), r);             // above the axis
  EXPECT_LE(a.p_WG.z(), 2 * r + 1e-6);  // at most the top
  // Closing up on screen is W +x: yaw 0.
  EXPECT_NEAR(std::min(a.yaw_W, kPi - a.yaw_W), 0.0, 1e-9);
  // Centroid: the middle of columns 200..440, 60 px from the grasp centre.
  EXPECT_NEAR(a.checks.centroid_px.x, 320.0, 0.01);
  EXPECT_NEAR(a.checks.centroid_px.y, 239.5, 0.5);
  EXPECT_NEAR(a.checks.centroid_offset_px, 60.0, 0.5);
  EXPECT_NEAR(a.p_W_centroid.y(), (319.5 - 320.0) * 1.66 / 530.0, 1e-3);
  EXPECT_NEAR(a.p_W_centroid.x(), 1.22, 1e-3);

  // Closing along the log instead (theta 0, W ∓y): yaw 90°, and the chord is the whole log.
  const GraspAnalysis along =
      AnalyseGrasp(s.frame, {260.0, 239.5, 30.0, 10.0, 0.0}, s.mask, settings, true);
  EXPECT_NEAR(along.yaw_W, kPi / 2, 1e-9);
  EXPECT_FALSE(along.passed);
  EXPECT_NE(along.rejection.find("exceeds the grapple"), std::string::npos) << along.rejection;
}

TEST(SanityChecks, SplitMaskIsOccluded) {
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  s.mask(cv::Rect(300, 0, 12, 480)).setTo(0);  // another log lies across it
  const GraspAnalysis a = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, {}, true);
  EXPECT_FALSE(a.checks.single_piece);
  EXPECT_FALSE(a.passed);
  EXPECT_NE(a.rejection.find("2 pieces"), std::string::npos) << a.rejection;
  // Not enforced: the figures are reported, the candidate passes.
  const GraspAnalysis lax = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, {}, false);
  EXPECT_FALSE(lax.checks.single_piece);
  EXPECT_TRUE(lax.passed);
}

/// The candidate failed check 4, and its rejection says `why`.
void ExpectLandingRefused(const GraspAnalysis& a, const std::string& why) {
  EXPECT_FALSE(a.passed);
  EXPECT_FALSE(a.checks.landing_zones_free);
  EXPECT_NE(a.rejection.find(why), std::string::npos) << a.rejection;
}

/// A log 8 cm thick along the image rows (columns 200..440, axis on row 239.5), a grasp across
/// it at column 260 and the checks' figures on it with nothing around; px_per_m at its axis depth.
struct LogAndGraspAcross {
  static constexpr double kRadius = 0.04;
  LogScene s = MakeLogScene(kRadius, 239.5, 200, 440);
  GraspRectangle grasp = AcrossTheLog(260.0, 239.5);
  GraspAnalysis clear = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  double px_per_m = 530.0 / (kCameraHeightM - kRadius);
};

TEST(SanityChecks, LandingZoneBlockedOnlyByWhatRisesAboveTheLog) {
  LogAndGraspAcross scene;
  ASSERT_TRUE(scene.clear.passed) << scene.clear.rejection;
  LogScene& s = scene.s;
  const GraspRectangle& grasp = scene.grasp;
  // The jaw moving down on screen lands 20..33 px below the axis row (opening/2 then 4 cm).
  const double px_per_m = scene.px_per_m;
  const int first = static_cast<int>(239.5 + scene.clear.checks.opening_px / 2.0) + 2;
  const cv::Rect in_zone(250, first, 20, static_cast<int>(0.03 * px_per_m));

  // A lower log there (top 6 cm, below this log's 8 cm top) leaves the zone free...
  s.frame.depth(in_zone).setTo(kCameraHeightM - 0.06);
  const GraspAnalysis lower = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  EXPECT_TRUE(lower.checks.landing_zones_free);
  EXPECT_TRUE(lower.passed) << lower.rejection;
  // ...unless the limit is the log's axis (4 cm, + 1 cm tolerance).
  PipelineSettings axis_limit;
  axis_limit.landing_limit_below_top_diameters = 0.5;
  const GraspAnalysis above_axis = AnalyseGrasp(s.frame, grasp, s.mask, axis_limit, true);
  EXPECT_FALSE(above_axis.checks.landing_zones_free);
  EXPECT_NE(above_axis.rejection.find("too high"), std::string::npos) << above_axis.rejection;
  // ...or lies further down by landing_limit_below_top_m: 8 cm less 0.25 d (2 cm) and 1.5 cm is
  // 4.5 cm, and the lower log's 6 cm is more than the 1 cm tolerance above it; with the diameters'
  // part alone (the limit at 6 cm, blocking above 7) it passes.
  PipelineSettings offset_limit;
  offset_limit.landing_limit_below_top_diameters = 0.25;
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, offset_limit, true).passed);
  offset_limit.landing_limit_below_top_m = 0.015;
  EXPECT_FALSE(AnalyseGrasp(s.frame, grasp, s.mask, offset_limit, true).checks.landing_zones_free);

  // A higher one (top 15 cm) blocks it.
  s.frame.depth(in_zone).setTo(kCameraHeightM - 0.15);
  const GraspAnalysis higher = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  EXPECT_FALSE(higher.checks.landing_zones_free);
  EXPECT_FALSE(higher.passed);
  EXPECT_NE(higher.rejection.find("landing zone"), std::string::npos) << higher.rejection;
  EXPECT_NE(higher.rejection.find("blocked"), std::string::npos) << higher.rejection;

  // The same obstacle beyond the zone (farther than the zone depth) does not matter.
  s.frame.depth(in_zone).setTo(kCameraHeightM);
  s.frame.depth(cv::Rect(250, first + static_cast<int>(0.06 * px_per_m), 20, 10))
      .setTo(kCameraHeightM - 0.15);
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, {}, true).passed);
}

TEST(SanityChecks, ALowerLogInTheJawsPathFailsItBeyondTheOpenTipItDoesNot) {
  // This log: top 8 cm up, axis 4 cm. A lower log beside it, top 6 cm up, first where the jaw
  // comes down (between the zone's start and its open tip), then beyond the open tip by more than
  // the jaw path's reach (1.25 cm, 4 px at this depth) but inside the 4 cm zone.
  LogAndGraspAcross scene;
  ASSERT_TRUE(scene.clear.passed) << scene.clear.rejection;
  const double tip_row = 239.5 + scene.clear.checks.opening_px / 2.0;  // the lower jaw's open tip
  const int reach_px = static_cast<int>(std::ceil(0.0125 * scene.px_per_m));
  LogScene& s = scene.s;
  const GraspRectangle& grasp = scene.grasp;
  const cv::Rect in_path(250, static_cast<int>(tip_row) - 3, 20, 5);
  const cv::Rect beyond_tip(250, static_cast<int>(tip_row) + reach_px + 2, 20, 6);
  PipelineSettings path;
  path.jaw_path_below_top_diameters = 0.5;  // the axis...
  path.jaw_path_below_top_m = 0.0125;       // ...less the reach: 2.75 cm up
  path.jaw_path_beyond_tip_m = 0.0125;

  s.frame.depth(in_path).setTo(kCameraHeightM - 0.06);
  // The zone's own limit (the top, + 1 cm) lets a lower log be; the jaw's path does not.
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, {}, true).passed);
  ExpectLandingRefused(AnalyseGrasp(s.frame, grasp, s.mask, path, true),
                       "the jaw behind the grasp centre meets something lower");
  // A log lower than where the tips close (2 cm up) is not in the way.
  s.frame.depth(in_path).setTo(kCameraHeightM - 0.02);
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, path, true).passed);

  // Beyond the open tip and its reach the jaw never comes: the zone's limit alone counts there.
  s.frame.depth(in_path).setTo(kCameraHeightM);
  s.frame.depth(beyond_tip).setTo(kCameraHeightM - 0.06);
  const GraspAnalysis beyond = AnalyseGrasp(s.frame, grasp, s.mask, path, true);
  EXPECT_TRUE(beyond.passed) << beyond.rejection;
  // ...unless the path is said to reach further.
  path.jaw_path_beyond_tip_m = 0.03;
  EXPECT_FALSE(AnalyseGrasp(s.frame, grasp, s.mask, path, true).passed);
}

TEST(SanityChecks, EdgeSmearIsShorterOnTheLeftOfAnEdge) {
  PipelineSettings settings;
  settings.edge_smear_px = 10.0;
  EXPECT_DOUBLE_EQ(EdgeSmearPx(settings, {-1.0, 0.0}), 10.0);  // no left value: one smear
  settings.edge_smear_left_px = 4.0;
  EXPECT_DOUBLE_EQ(EdgeSmearPx(settings, {-1.0, 0.0}), 4.0);
  EXPECT_DOUBLE_EQ(EdgeSmearPx(settings, {1.0, 0.0}), 10.0);
  EXPECT_DOUBLE_EQ(EdgeSmearPx(settings, {0.0, 1.0}), 10.0);
  EXPECT_DOUBLE_EQ(EdgeSmearPx(settings, {0.0, -1.0}), 10.0);
  EXPECT_NEAR(EdgeSmearPx(settings, {-0.6, 0.8}), 10.0 - 0.6 * 6.0, 1e-12);
}

TEST(SanityChecks, LandingZonesSkipTheSmearedEdge) {
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  const GraspAnalysis clear = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, {}, true);
  ASSERT_TRUE(clear.passed) << clear.rejection;
  // Stereo depth carries the log's top 6 px on beyond its lower edge (down on screen), where the
  // lower jaw's zone begins: the zone sees a log-high strip.
  int last_row = 0;
  for (int row = 0; row < s.mask.rows; ++row) {
    if (s.mask.at<unsigned char>(row, 260) != 0) last_row = row;
  }
  s.frame.depth(cv::Rect(200, last_row + 1, 241, 6)).setTo(kCameraHeightM - 2 * r);
  PipelineSettings settings;
  settings.landing_limit_below_top_diameters =
      0.9;  // as graspd.yaml: nothing near the log's height
  settings.landing_zone_gap_m = 0.0;
  settings.edge_smear_px = 4.0;
  const GraspAnalysis short_skip =
      AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true);
  EXPECT_FALSE(short_skip.passed);
  EXPECT_NE(short_skip.rejection.find("blocked"), std::string::npos) << short_skip.rejection;
  settings.edge_smear_px = 8.0;
  const GraspAnalysis skipped =
      AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true);
  EXPECT_TRUE(skipped.passed) << skipped.rejection;
  // The zones face up and down the image: a shorter smear on the left changes nothing here.
  settings.edge_smear_left_px = 2.0;
  EXPECT_TRUE(AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true).passed);
}

TEST(SanityChecks, ALandingZoneOnTheFloorIsFreeWhereOnlyTheDepthSaysSomethingIsThere) {
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  int last_row = 0;
  for (int row = 0; row < s.mask.rows; ++row) {
    if (s.mask.at<unsigned char>(row, 260) != 0) last_row = row;
  }
  // The log's top carried 12 px onto the floor below its lower edge, past any edge_smear_px.
  const cv::Rect smear(200, last_row + 1, 241, 12);
  s.frame.depth(smear).setTo(kCameraHeightM - 2 * r);
  PipelineSettings settings;
  settings.landing_limit_below_top_diameters = 0.9;
  settings.edge_smear_px = 4.0;
  const cv::Mat foreground = s.mask.clone();  // the image sees the log and the floor beside it
  const GraspRectangle grasp = AcrossTheLog(260.0, 239.5);
  const GraspAnalysis depth_only = AnalyseGrasp(s.frame, foreground, grasp, s.mask, settings, true);
  EXPECT_FALSE(depth_only.passed);  // the key is off: the depth alone blocks the zone
  EXPECT_NE(depth_only.rejection.find("behind the grasp centre blocked"), std::string::npos)
      << depth_only.rejection;
  settings.blocked_needs_foreground = true;
  const GraspAnalysis gated = AnalyseGrasp(s.frame, foreground, grasp, s.mask, settings, true);
  EXPECT_TRUE(gated.passed) << gated.rejection;
  // Without a foreground the key cannot gate anything.
  EXPECT_FALSE(AnalyseGrasp(s.frame, cv::Mat(), grasp, s.mask, settings, true).passed);
  EXPECT_THROW(AnalyseGrasp(s.frame, foreground(cv::Rect(0, 0, 320, 240)).clone(), grasp, s.mask,
                            settings, true),
               std::invalid_argument);
  // A neighbour the image sees where the depth is high blocks the zone as before.
  cv::Mat with_neighbour = foreground.clone();
  with_neighbour(smear).setTo(255);
  const GraspAnalysis neighbour =
      AnalyseGrasp(s.frame, with_neighbour, grasp, s.mask, settings, true);
  EXPECT_FALSE(neighbour.passed);
  EXPECT_NE(neighbour.rejection.find("blocked"), std::string::npos) << neighbour.rejection;
}

TEST(SanityChecks, ALogHigherWhereTheGrappleComesDownFailsTheFootprint) {
  // This log (columns 100..274, top 8 cm up) ends 12 px beyond the grasp; a thicker log lies over
  // the floor right beyond its end (columns 277..320, top 15 cm up), across the jaws' path but
  // beyond the 0.08 m zones along the log (±13 px at this depth, 1 px ≈ 3.1 mm).
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 100, 274);
  const GraspRectangle grasp = AcrossTheLog(262.0, 239.5);
  PipelineSettings settings;
  settings.landing_limit_below_top_diameters = 0.9;
  ASSERT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);
  s.frame.depth(cv::Rect(277, 150, 44, 180)).setTo(kCameraHeightM - 0.15);
  // The zones alone do not see it.
  const GraspAnalysis zones = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_TRUE(zones.passed) << zones.rejection;
  // The footprint as wide as the zones does not either; 0.12 m along the log (±19 px) does.
  settings.footprint_tolerance_m = 0.02;
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);
  settings.footprint_width_m = 0.12;
  ExpectLandingRefused(AnalyseGrasp(s.frame, grasp, s.mask, settings, true),
                       "higher than the log where the grapple comes down");
  // The foreground does not gate it: the image agreeing there is floor changes nothing.
  settings.blocked_needs_foreground = true;
  EXPECT_FALSE(AnalyseGrasp(s.frame, s.mask.clone(), grasp, s.mask, settings, true).passed);
  // A neighbour no higher than this log's top (within the tolerance) is not in the grapple's way.
  s.frame.depth(cv::Rect(277, 150, 44, 180)).setTo(kCameraHeightM - 2 * r - 0.01);
  const GraspAnalysis level = AnalyseGrasp(s.frame, s.mask.clone(), grasp, s.mask, settings, true);
  EXPECT_TRUE(level.passed) << level.rejection;
}

TEST(SanityChecks, ALogLyingOverTheEndFailsCheckFive) {
  // A log over the end of this one (columns 200..440): it covers columns 420..450 of this log's
  // rows and beyond, its top 14 cm up where this log's top is 8 cm; this log's mask stops at 420.
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  s.mask(cv::Rect(420, 0, s.mask.cols - 420, s.mask.rows)).setTo(0);
  const GraspRectangle grasp = AcrossTheLog(300.0, 239.5);
  PipelineSettings settings;
  settings.covered_ring_m = 0.02;
  ASSERT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);  // nothing on it yet

  s.frame.depth(cv::Rect(420, 200, 30, 80)).setTo(kCameraHeightM - 0.14);
  const GraspAnalysis covered = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_FALSE(covered.passed);
  EXPECT_GT(covered.checks.covered_fraction, settings.max_covered_fraction);
  EXPECT_NE(covered.rejection.find("pinned"), std::string::npos) << covered.rejection;
  // Off (the default), the same scene passes; the figure is not computed.
  const GraspAnalysis off = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  EXPECT_TRUE(off.passed) << off.rejection;
  // Not enforced: reported, but the candidate passes.
  const GraspAnalysis report_only = AnalyseGrasp(s.frame, grasp, s.mask, settings, false);
  EXPECT_TRUE(report_only.passed);
  EXPECT_GT(report_only.checks.covered_fraction, settings.max_covered_fraction);

  // A lower log against it (top 6 cm) does not count.
  s.frame.depth(cv::Rect(420, 200, 30, 80)).setTo(kCameraHeightM - 0.06);
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);
}

TEST(SanityChecks, CheckFiveBandTellsALogOnItFromAHigherNeighbourBesideIt) {
  // The log of the scenes above (columns 200..440) and a higher neighbour against its long edge
  // near one end (top 14 cm, columns 370..450, clear of the landing zones at column 250): the
  // whole ring sees it, a band of half a diameter around the log's axis does not.
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  const cv::Rect on = cv::boundingRect(s.mask);
  s.frame.depth(cv::Rect(370, on.y + on.height, 80, 32)).setTo(kCameraHeightM - 0.14);
  const GraspRectangle grasp = AcrossTheLog(250.0, 239.5);
  PipelineSettings ring;
  ring.covered_ring_m = 0.02;
  const GraspAnalysis whole = AnalyseGrasp(s.frame, grasp, s.mask, ring, true);
  EXPECT_FALSE(whole.passed);
  EXPECT_NE(whole.rejection.find("pinned"), std::string::npos) << whole.rejection;
  PipelineSettings band = ring;
  band.covered_band_diameters = 0.5;
  const GraspAnalysis beside = AnalyseGrasp(s.frame, grasp, s.mask, band, true);
  EXPECT_TRUE(beside.passed) << beside.rejection;
  EXPECT_EQ(beside.checks.covered_fraction, 0.0);

  // A log over its end (its mask stops at column 420, the other log's top 14 cm there) crosses
  // the axis: the band still sees it.
  LogScene end = MakeLogScene(r, 239.5, 200, 440);
  end.mask(cv::Rect(420, 0, end.mask.cols - 420, end.mask.rows)).setTo(0);
  end.frame.depth(cv::Rect(420, 200, 30, 80)).setTo(kCameraHeightM - 0.14);
  const GraspAnalysis over_end = AnalyseGrasp(end.frame, grasp, end.mask, band, true);
  EXPECT_FALSE(over_end.passed);
  EXPECT_NE(over_end.rejection.find("pinned"), std::string::npos) << over_end.rejection;
}

TEST(SanityChecks, BandHoldsThePointsNearItsLine) {
  const Band band{{10.0, 10.0}, {1.0, 0.0}, 3.0, {}, 0.0};  // no gap
  EXPECT_TRUE(band.Contains({100.0, 12.9}));
  EXPECT_TRUE(band.Contains({-50.0, 7.1}));
  EXPECT_FALSE(band.Contains({10.0, 13.5}));
  EXPECT_TRUE(Band{}.Contains({1e6, -1e6}));  // no limit
  // A gap along the line: 5 px either side of x = 50 are out, whatever their distance from it.
  Band gap = band;
  gap.gap_centre = {50.0, 40.0};
  gap.gap_half_px = 5.0;
  EXPECT_FALSE(gap.Contains({52.0, 11.0}));
  EXPECT_FALSE(gap.Contains({45.5, 9.0}));
  EXPECT_TRUE(gap.Contains({56.0, 11.0}));
  EXPECT_FALSE(gap.Contains({56.0, 14.0}));  // beyond the gap but outside the band
}

TEST(SanityChecks, GraspDepthComesFromTheLogNearTheGrasp) {
  // The same log, lying askew: its surface rises 8 cm from column 200 to column 440 (one end on
  // another log). A grasp near the low end must get the height there, not the mask's median one.
  const double r = 0.04;
  const LogScene flat = MakeLogScene(r, 239.5, 200, 440);
  const GraspRectangle grasp = AcrossTheLog(220.0, 239.5);
  const GraspAnalysis level = AnalyseGrasp(flat.frame, grasp, flat.mask, {}, true);
  ASSERT_TRUE(std::isfinite(level.p_WG.z()));
  LogScene askew = MakeLogScene(r, 239.5, 200, 440);
  const auto rise = [](double col) { return 0.08 * (col - 200.0) / 240.0; };
  for (int row = 0; row < askew.frame.depth.rows; ++row) {
    for (int col = 200; col <= 440; ++col) {
      if (askew.mask.at<unsigned char>(row, col) != 0) {
        askew.frame.depth.at<float>(row, col) -= static_cast<float>(rise(col));
      }
    }
  }
  const GraspAnalysis a = AnalyseGrasp(askew.frame, grasp, askew.mask, {}, false);
  // Within 1 cm of the surface at the grasp; the whole mask's median lies 3.3 cm higher.
  EXPECT_NEAR(a.p_WG.z(), level.p_WG.z() + rise(220.0), 0.01);
  EXPECT_LT(a.p_WG.z(), level.p_WG.z() + rise(320.0) - 0.02);
}

TEST(SanityChecks, CoveredRingCountsOnlyTheRingAroundTheMask) {
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  // Points high above the log but far from it (60 px) are outside a 10 px ring.
  s.frame.depth(cv::Rect(100, 100, 20, 20)).setTo(kCameraHeightM - 0.5);
  const double top = 2.0 * r;
  const CoveredRing far = CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02);
  EXPECT_GT(far.valid_px, 0);
  EXPECT_EQ(far.higher_px, 0);
  // The same just beside the mask's long edge are in it.
  const cv::Rect on = cv::boundingRect(s.mask);
  s.frame.depth(cv::Rect(300, on.y - 5, 20, 4)).setTo(kCameraHeightM - 0.5);
  const CoveredRing near = CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02);
  EXPECT_EQ(near.higher_px, 80);
  EXPECT_NEAR(near.Fraction(), 80.0 / near.valid_px, 1e-12);
  EXPECT_EQ(
      CheckCoveredRing(s.frame, cv::Mat::zeros(s.mask.size(), CV_8U), 10.0, top, 0.02).valid_px, 0);
}

TEST(SanityChecks, CoveredRingSumsTheHigherPointsLeverAndFollowsTheLogsSlope) {
  // The block of the test above just beside the long edge (columns 300..319, 4 rows), 0.42 m
  // above the log's top: each point's excess × its distance along +x from column 250 × 3 mm ×
  // 1e-5 m², summed: 0.42 × 4 × (50 + … + 69) × 3e-8.
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  const cv::Rect on = cv::boundingRect(s.mask);
  s.frame.depth(cv::Rect(300, on.y - 5, 20, 4)).setTo(kCameraHeightM - 0.5);
  const double top = 2.0 * r;
  const Lever lever{{250.0, 239.5}, {1.0, 0.0}, 0.003, 1e-5};
  const CoveredRing level = CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02, {}, lever);
  EXPECT_EQ(level.higher_px, 80);
  EXPECT_NEAR(level.excess_lever_m4, 0.42 * 4 * 1190 * 3e-8, 1e-9);
  // Without a lever the sum is not made; a gap in the band leaves the points out of the count but
  // not out of the sum (their lever says what they weigh).
  EXPECT_EQ(CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02).excess_lever_m4, 0.0);
  const Band gap{{}, {1.0, 0.0}, 0.0, {310.0, 239.5}, 20.0};
  const CoveredRing gapped = CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02, gap, lever);
  EXPECT_EQ(gapped.higher_px, 0);
  EXPECT_NEAR(gapped.excess_lever_m4, level.excess_lever_m4, 1e-12);
  // The limit rising 3.8 mm a column from column 200 (the floor stays below it): the block is
  // more than 0.02 m above it only where 0.42 − 0.0038 × (col − 200) > 0.02, columns 300..305.
  const Slope slope{{200.0, 239.5}, {1.0, 0.0}, 0.0038};
  const CoveredRing sloped = CheckCoveredRing(s.frame, s.mask, 10.0, top, 0.02, {}, {}, slope);
  EXPECT_EQ(sloped.higher_px, 6 * 4);
}

TEST(SanityChecks, CheckFiveByMomentLetsALoadNearTheJawsBeAndRefusesOneFarOut) {
  // A log over the end of this one (its top 14 cm up at columns 420..450; this log's mask stops
  // at 420): check 5's ring sees it whichever the grasp. By moment, its weight about the jaws
  // grows with its lever, from the grasp to columns 420..427 (the ring beyond the mask's end):
  // about 7 to 9 times as much from column 240 as from column 400. A limit between the two
  // passes the near grasp and refuses the far one, naming the moment.
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  s.mask(cv::Rect(420, 0, s.mask.cols - 420, s.mask.rows)).setTo(0);
  s.frame.depth(cv::Rect(420, 200, 30, 80)).setTo(kCameraHeightM - 0.14);
  const GraspRectangle near = AcrossTheLog(400.0, 239.5);
  const GraspRectangle far = AcrossTheLog(240.0, 239.5);
  PipelineSettings settings;
  settings.covered_ring_m = 0.02;
  EXPECT_FALSE(AnalyseGrasp(s.frame, near, s.mask, settings, true).passed);
  EXPECT_FALSE(AnalyseGrasp(s.frame, far, s.mask, settings, true).passed);

  settings.covered_load_length_m = 1.0;  // the figures, not yet the check
  const GraspAnalysis near_figures = AnalyseGrasp(s.frame, near, s.mask, settings, true);
  const GraspAnalysis far_figures = AnalyseGrasp(s.frame, far, s.mask, settings, true);
  EXPECT_FALSE(near_figures.passed);
  EXPECT_EQ(near_figures.checks.own_moment_nm, 0.0);  // not traced: its length is unknown
  const double near_nm = std::abs(near_figures.checks.load_moment_nm);
  const double far_nm = std::abs(far_figures.checks.load_moment_nm);
  EXPECT_GT(near_nm, 0.0);
  EXPECT_GT(far_nm / near_nm, 6.5);
  EXPECT_LT(far_nm / near_nm, 9.5);
  // The same side of both grasps: the same sign.
  EXPECT_GT(near_figures.checks.load_moment_nm * far_figures.checks.load_moment_nm, 0.0);

  settings.max_load_moment_nm = std::sqrt(near_nm * far_nm);
  const GraspAnalysis near_checked = AnalyseGrasp(s.frame, near, s.mask, settings, true);
  EXPECT_TRUE(near_checked.passed) << near_checked.rejection;
  const GraspAnalysis far_checked = AnalyseGrasp(s.frame, far, s.mask, settings, true);
  EXPECT_FALSE(far_checked.passed);
  EXPECT_NE(far_checked.rejection.find("the load about the jaws"), std::string::npos)
      << far_checked.rejection;
  EXPECT_NE(far_checked.rejection.find("likely pinned"), std::string::npos);
}

TEST(SanityChecks, CheckFiveByMomentAddsTheLogsOwnWeightAboutTheJaws) {
  // The plain log (columns 200..440), traced: its own weight, 800 kg/m³ × g × π/4 × d² × the
  // traced length, at its middle's lever from the grasp along the axis (m at the axis depth).
  const double r = 0.04;
  const LogScene s = MakeLogScene(r, 239.5, 200, 440);
  const GraspRectangle grasp = AcrossTheLog(260.0, 239.5);
  PipelineSettings settings;
  settings.covered_ring_m = 0.02;
  settings.trace_tolerance_m = 0.02;
  settings.covered_load_length_m = 1.0;
  const GraspAnalysis a = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  ASSERT_TRUE(a.passed) << a.rejection;
  EXPECT_EQ(a.checks.load_moment_nm, 0.0);  // nothing higher around it
  const double m_per_px = (kCameraHeightM - r) / 530.0;
  const double lever_m = std::abs(a.checks.log_middle_px.x - 260.0) * m_per_px;
  const double weight_n =
      800.0 * 9.81 * kPi / 4.0 * a.diameter_m * a.diameter_m * a.checks.traced_length_m;
  EXPECT_GT(lever_m, 0.15);
  EXPECT_NEAR(std::abs(a.checks.own_moment_nm), weight_n * lever_m, 0.02 * weight_n * lever_m);
  // A limit below it refuses nothing: the moment only weighs what lies on the log, and the ring
  // sees nothing (check 3 limits the log's own weight).
  settings.max_load_moment_nm = 0.5 * std::abs(a.checks.own_moment_nm);
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);
}

TEST(SanityChecks, CheckFiveAlongTheLogSeesWhatLiesOnTheLowEndOfASlopingLog) {
  // The log rises 0.10 m from column 200 to 440 and a block lies over its low end (columns
  // 200..229, 14 cm up; the mask starts at 230, where the log's top is about 9 cm up). The whole
  // mask's top (its high end, about 17 cm) hides the block; the log's top along its axis does not.
  const double r = 0.04;
  LogScene s = MakeLogScene(r, 239.5, 200, 440);
  for (int row = 0; row < s.mask.rows; ++row) {
    for (int col = 200; col <= 440; ++col) {
      if (s.mask.at<unsigned char>(row, col) != 0) {
        s.frame.depth.at<float>(row, col) -= static_cast<float>(0.10 * (col - 200) / 240.0);
      }
    }
  }
  s.mask(cv::Rect(0, 0, 230, s.mask.rows)).setTo(0);
  s.frame.depth(cv::Rect(200, 200, 30, 80)).setTo(kCameraHeightM - 0.14);
  const GraspRectangle grasp = AcrossTheLog(400.0, 239.5);
  PipelineSettings settings;
  settings.covered_ring_m = 0.02;
  settings.trace_tolerance_m = 0.02;
  const GraspAnalysis whole = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_TRUE(whole.passed) << whole.rejection;
  EXPECT_EQ(whole.checks.covered_fraction, 0.0);
  settings.covered_top_along_log = true;
  const GraspAnalysis along = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_FALSE(along.passed);
  EXPECT_GT(along.checks.covered_fraction, settings.max_covered_fraction);
  EXPECT_NE(along.rejection.find("likely pinned"), std::string::npos) << along.rejection;
  // Untraced, the log's line is unknown and the whole mask's top stands.
  settings.trace_tolerance_m = 0.0;
  EXPECT_EQ(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).checks.covered_fraction, 0.0);
}

TEST(SanityChecks, LandingZoneCoversTheGapBetweenTheLogAndTheOpenJaw) {
  // The grasp centre 8 px below the axis row: the opening reaches the upper edge (21 px away) and
  // the lower jaw opens 21 px + margin below the centre, 16 px beyond the log's lower edge.
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  const GraspRectangle grasp = AcrossTheLog(260.0, 247.5);
  const GraspAnalysis clear = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  ASSERT_TRUE(clear.passed) << clear.rejection;
  // A higher neighbour in that gap, inside the opening: the closing jaw sweeps through it.
  s.frame.depth(cv::Rect(250, 258, 20, 10)).setTo(kCameraHeightM - 0.15);
  const GraspAnalysis blocked = AnalyseGrasp(s.frame, grasp, s.mask, {}, true);
  EXPECT_FALSE(blocked.checks.landing_zones_free);
  EXPECT_NE(blocked.rejection.find("landing zone behind"), std::string::npos) << blocked.rejection;
}

TEST(SanityChecks, ClosingAlongTheMasksLogFailsCheckSeven) {
  // The log runs along image x; closing straight up crosses it, 35 degrees off does not.
  const LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  PipelineSettings settings;
  settings.max_axis_angle_deg = 20.0;
  const GraspAnalysis across =
      AnalyseGrasp(s.frame, AcrossTheLog(300.0, 239.5), s.mask, settings, true);
  EXPECT_TRUE(across.passed) << across.rejection;
  EXPECT_LT(across.checks.axis_angle_deg, 1.0);
  GraspRectangle slanted = AcrossTheLog(300.0, 239.5);
  slanted.theta += 35.0 * kPi / 180.0;
  const GraspAnalysis off = AnalyseGrasp(s.frame, slanted, s.mask, settings, true);
  EXPECT_NEAR(off.checks.axis_angle_deg, 35.0, 1.0);
  EXPECT_FALSE(off.passed);
  EXPECT_NE(off.rejection.find("another log"), std::string::npos) << off.rejection;
  EXPECT_TRUE(AnalyseGrasp(s.frame, slanted, s.mask, {}, true).passed);  // off by default
}

TEST(SanityChecks, LandingZoneOutsideTheImageIsNotFree) {
  // The log's axis 12 px from the bottom edge: the lower jaw would land off the image.
  const LogScene s = MakeLogScene(0.04, 467.0, 200, 440);
  const GraspAnalysis a = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 467.0), s.mask, {}, true);
  EXPECT_FALSE(a.checks.landing_zones_free);
  EXPECT_NE(a.rejection.find("leaves the image"), std::string::npos) << a.rejection;
}

TEST(SanityChecks, CentroidFarFromTheGraspFailsWhenLimited) {
  const LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  PipelineSettings settings;
  settings.max_centroid_offset_m = 0.1;  // the centroid lies 60 px ≈ 0.19 m away
  const GraspAnalysis a = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true);
  EXPECT_FALSE(a.passed);
  EXPECT_NE(a.rejection.find("centroid"), std::string::npos) << a.rejection;
  settings.max_centroid_offset_m = 0.3;
  EXPECT_TRUE(AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, settings, true).passed);
}

TEST(SanityChecks, CheckThreeMomentLetsAThinLogBeHeldFartherFromItsMiddle) {
  // The same grasp 60 px (≈ 0.19 m) from the centroid on a log of 8 cm and one of 4 cm: distance
  // × diameter² is 4x smaller on the thin one. A limit between the two passes only the thin log.
  PipelineSettings settings;
  settings.max_centroid_moment_m3 = 0.5e-3;  // thick: ~0.19 x 0.08² = 1.2e-3; thin: 0.3e-3
  const LogScene thick = MakeLogScene(0.04, 239.5, 200, 440);
  const GraspAnalysis a =
      AnalyseGrasp(thick.frame, AcrossTheLog(260.0, 239.5), thick.mask, settings, true);
  EXPECT_NEAR(a.diameter_m, 0.08, 0.01);
  EXPECT_FALSE(a.passed);
  EXPECT_NE(a.rejection.find("would slip"), std::string::npos) << a.rejection;
  const LogScene thin = MakeLogScene(0.02, 239.5, 200, 440);
  const GraspAnalysis b =
      AnalyseGrasp(thin.frame, AcrossTheLog(260.0, 239.5), thin.mask, settings, true);
  EXPECT_NEAR(b.diameter_m, 0.04, 0.01);
  EXPECT_TRUE(b.passed) << b.rejection;
  // Off (0), the thick log passes too.
  EXPECT_TRUE(AnalyseGrasp(thick.frame, AcrossTheLog(260.0, 239.5), thick.mask, {}, true).passed);
}

TEST(SanityChecks, TraceFollowsTheLogBeyondAShortMaskToItsEnds) {
  // The log spans columns 200..440 but its mask only 200..320 (a mask that stopped short).
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  s.mask(cv::Rect(321, 0, s.mask.cols - 321, s.mask.rows)).setTo(0);
  const auto centroid = MaskCentroid(s.mask);
  ASSERT_TRUE(centroid.has_value());
  const auto trace = TraceLog(s.frame, s.mask, *centroid, MaskAxis(s.mask), 26.0, 0.02, 400.0);
  ASSERT_TRUE(trace.has_value());
  // Along +x from the centroid (260): the mask reaches 320, the log 440, and both end at 200.
  const double sign = MaskAxis(s.mask).x > 0 ? 1.0 : -1.0;
  const double hi = sign > 0 ? trace->hi_px : -trace->lo_px;
  const double lo = sign > 0 ? trace->lo_px : -trace->hi_px;
  EXPECT_NEAR(centroid->x + hi, 440.0, 2.0);
  EXPECT_NEAR(centroid->x + lo, 200.0, 2.0);
  EXPECT_NEAR(trace->middle_px.x, 320.0, 2.0);
  EXPECT_NEAR(trace->middle_px.y, 239.5, 0.5);
  EXPECT_NEAR(trace->middle_height_W_m, 0.08, 0.005);              // the top of a log of 8 cm
  EXPECT_FALSE(trace->lo_under_higher || trace->hi_under_higher);  // floor beyond both ends

  // A higher log over it at columns 380..410: the trace stops there, under something higher.
  s.frame.depth(cv::Rect(380, 180, 31, 120)).setTo(kCameraHeightM - 0.16);
  const auto under = TraceLog(s.frame, s.mask, *centroid, MaskAxis(s.mask), 26.0, 0.02, 400.0);
  ASSERT_TRUE(under.has_value());
  EXPECT_NEAR(centroid->x + (sign > 0 ? under->hi_px : -under->lo_px), 379.0, 2.0);
  EXPECT_TRUE(sign > 0 ? under->hi_under_higher : under->lo_under_higher);
  // A log as high as this one across its path beyond the end (columns 441..470, rows 150..330,
  // flat at its top): the band alone matches there, but nothing beside the path drops off, so the
  // trace ends at the log's own end.
  LogScene crossed = MakeLogScene(0.04, 239.5, 200, 440);
  crossed.mask(cv::Rect(321, 0, crossed.mask.cols - 321, crossed.mask.rows)).setTo(0);
  crossed.frame.depth(cv::Rect(441, 150, 30, 181)).setTo(kCameraHeightM - 0.078);
  const auto stopped =
      TraceLog(crossed.frame, crossed.mask, *centroid, MaskAxis(crossed.mask), 26.0, 0.02, 400.0);
  ASSERT_TRUE(stopped.has_value());
  EXPECT_NEAR(centroid->x + (sign > 0 ? stopped->hi_px : -stopped->lo_px), 440.0, 2.0);

  // The walk is bounded.
  const auto short_walk = TraceLog(s.frame, s.mask, *centroid, MaskAxis(s.mask), 26.0, 0.02, 10.0);
  ASSERT_TRUE(short_walk.has_value());
  EXPECT_NEAR(centroid->x + (sign > 0 ? short_walk->hi_px : -short_walk->lo_px), 330.0, 1.5);
}

TEST(SanityChecks, TracedMiddleMovesTheCentroidAndCheckFiveSeesWhatLiesOverTheEnd) {
  // The short mask of the last test, a grasp at column 300 and a log over the far end (420..450,
  // 14 cm high): the mask's centroid (260) lies 40 px from the grasp, the traced middle 10 px;
  // the ring around the short mask sees only the log itself beyond 320, the traced log's ring the
  // log over its end.
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  s.mask(cv::Rect(321, 0, s.mask.cols - 321, s.mask.rows)).setTo(0);
  s.frame.depth(cv::Rect(420, 200, 30, 80)).setTo(kCameraHeightM - 0.14);
  const GraspRectangle grasp = AcrossTheLog(300.0, 239.5);
  PipelineSettings settings;
  settings.covered_ring_m = 0.02;
  const GraspAnalysis plain = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_TRUE(plain.passed) << plain.rejection;
  EXPECT_NEAR(plain.checks.log_middle_px.x, 260.0, 1.0);
  EXPECT_EQ(plain.checks.traced_length_px, 0.0);
  settings.trace_tolerance_m = 0.02;
  const GraspAnalysis traced = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_NEAR(traced.checks.log_middle_px.x, 309.5, 2.0);  // columns 200..419 visible
  EXPECT_NEAR(traced.checks.traced_length_px, 219.0, 3.0);
  EXPECT_NEAR(traced.p_W_centroid.y(), -(309.5 - 319.5) / 530.0 * (kCameraHeightM - 0.08), 0.005);
  EXPECT_FALSE(traced.passed);
  EXPECT_NE(traced.rejection.find("pinned"), std::string::npos) << traced.rejection;

  // The traced log is 220 px ≈ 0.67 m long: a limit of 0.5 m leaves the mask centroid in use.
  settings.max_log_length_m = 0.5;
  const GraspAnalysis too_long = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_EQ(too_long.checks.traced_length_px, 0.0);
  EXPECT_NEAR(too_long.checks.log_middle_px.x, 260.0, 1.0);
  settings.max_log_length_m = 0.9;
  EXPECT_NEAR(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).checks.log_middle_px.x, 309.5,
              2.0);
}

TEST(SanityChecks, RequireTraceRejectsALogWhoseMiddleIsUnknown) {
  // The short mask of the tests above on a plain log (columns 200..440): traced, it passes and
  // its traced length is recorded in metres; a length limit below it leaves the log untraced,
  // which require_trace rejects, naming why; without require_trace the mask centroid is used.
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  s.mask(cv::Rect(321, 0, s.mask.cols - 321, s.mask.rows)).setTo(0);
  const GraspRectangle grasp = AcrossTheLog(300.0, 239.5);
  PipelineSettings settings;
  settings.trace_tolerance_m = 0.02;
  settings.require_trace = true;
  const GraspAnalysis traced = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_TRUE(traced.passed) << traced.rejection;
  EXPECT_NEAR(traced.checks.traced_length_px, 240.0, 3.0);
  // 240 px at the axis (camera height − a radius) with f = 530 px.
  EXPECT_NEAR(traced.checks.traced_length_m, 240.0 / 530.0 * (kCameraHeightM - 0.02), 0.01);
  // The mask ends at column 320, the log at 439: the trace ran 120 px past it.
  EXPECT_NEAR(traced.checks.traced_beyond_mask_m, 120.0 / 530.0 * (kCameraHeightM - 0.02), 0.01);

  settings.max_log_length_m = 0.5;
  const GraspAnalysis refused = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_FALSE(refused.passed);
  EXPECT_EQ(refused.checks.traced_length_m, 0.0);
  EXPECT_NE(refused.rejection.find("log not traced beyond its mask (traced "), std::string::npos)
      << refused.rejection;
  EXPECT_NE(refused.rejection.find("longer than any log (0.5 m)): its middle is unknown"),
            std::string::npos)
      << refused.rejection;
  // Only enforced checks reject.
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, false).rejection.empty());
  settings.require_trace = false;
  EXPECT_TRUE(AnalyseGrasp(s.frame, grasp, s.mask, settings, true).passed);
}

TEST(SanityChecks, TraceFromTheGraspEndsTheLogAtAGapInsideItsMask) {
  // A 6 cm log at columns 200..320 and its mask, which also took in another log in line with it
  // at 380..440, beyond 59 px of floor. From the mask's ends the trace spans both (middle 320);
  // from the grasp (column 260) the floor in between ends the log at 320 (middle 260).
  LogScene s = MakeLogScene(0.03, 239.5, 200, 320);
  const LogScene other = MakeLogScene(0.03, 239.5, 380, 440);
  const cv::Rect far(380, 0, 61, 480);
  other.frame.depth(far).copyTo(s.frame.depth(far));
  other.mask(far).copyTo(s.mask(far));
  const GraspRectangle grasp = AcrossTheLog(260.0, 239.5);
  PipelineSettings settings;
  settings.trace_tolerance_m = 0.02;
  const GraspAnalysis ends = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_NEAR(ends.checks.log_middle_px.x, 320.0, 2.0);
  EXPECT_NEAR(ends.checks.traced_length_px, 240.0, 3.0);
  settings.trace_from_grasp = true;
  const GraspAnalysis from_grasp = AnalyseGrasp(s.frame, grasp, s.mask, settings, true);
  EXPECT_NEAR(from_grasp.checks.log_middle_px.x, 260.0, 2.0);
  EXPECT_NEAR(from_grasp.checks.traced_length_px, 120.0, 3.0);
  EXPECT_EQ(from_grasp.checks.traced_beyond_mask_m, 0.0);

  // The far log lying off the line (its axis 50 px lower) tilts the whole mask's principal
  // axis; the trace follows the axis of the mask near the grasp and still finds 200..320.
  LogScene tilted = MakeLogScene(0.03, 239.5, 200, 320);
  const LogScene lower = MakeLogScene(0.03, 289.5, 380, 440);
  lower.frame.depth(far).copyTo(tilted.frame.depth(far));
  lower.mask(far).copyTo(tilted.mask(far));
  const GraspAnalysis near_axis = AnalyseGrasp(tilted.frame, grasp, tilted.mask, settings, true);
  EXPECT_NEAR(near_axis.checks.log_middle_px.x, 260.0, 2.0);
  EXPECT_NEAR(near_axis.checks.log_middle_px.y, 239.5, 1.0);
  EXPECT_NEAR(near_axis.checks.traced_length_px, 120.0, 3.0);

  // A log lying across (14 cm high at columns 300..330) splits the mask of a log at 200..440 in
  // two: from the grasp the trace passes under it to the far end, as from the mask's ends.
  LogScene crossed = MakeLogScene(0.03, 239.5, 200, 440);
  crossed.frame.depth(cv::Rect(300, 0, 31, 480)).setTo(kCameraHeightM - 0.14);
  crossed.mask(cv::Rect(300, 0, 31, 480)).setTo(0);
  const GraspAnalysis under = AnalyseGrasp(crossed.frame, grasp, crossed.mask, settings, true);
  EXPECT_NEAR(under.checks.log_middle_px.x, 320.0, 2.0);
  EXPECT_NEAR(under.checks.traced_length_px, 240.0, 3.0);
}

TEST(SanityChecks, ATraceThatClimbsFarAboveTheMaskIsNotUsed) {
  // A surface rising 1 mm a pixel along the log from column 200, its mask only 200..240 (top at
  // most 0.12 m): the trace follows the slope 300 px and more, so its middle would lie over 0.2 m
  // high, more than a diameter (0.08 m) above anything the mask saw. Not used.
  LogScene s = MakeLogScene(0.04, 239.5, 200, 639);
  for (int row = 0; row < s.frame.depth.rows; ++row) {
    for (int col = 200; col <= 639; ++col) {
      if (s.mask.at<unsigned char>(row, col) != 0) {
        s.frame.depth.at<float>(row, col) -= static_cast<float>(0.001 * (col - 200));
      }
    }
  }
  s.mask(cv::Rect(241, 0, s.mask.cols - 241, s.mask.rows)).setTo(0);
  PipelineSettings settings;
  settings.trace_tolerance_m = 0.02;
  const auto centroid = MaskCentroid(s.mask);
  ASSERT_TRUE(centroid.has_value());
  const auto climbed = TraceLog(s.frame, s.mask, *centroid, MaskAxis(s.mask), 26.0, 0.02, 500.0);
  ASSERT_TRUE(climbed.has_value());
  EXPECT_GT(climbed->hi_px - climbed->lo_px, 300.0);  // it did follow the slope
  EXPECT_GT(climbed->middle_height_W_m, 0.2);
  const GraspAnalysis a =
      AnalyseGrasp(s.frame, AcrossTheLog(220.0, 239.5), s.mask, settings, false);
  EXPECT_EQ(a.checks.traced_length_px, 0.0);
  EXPECT_NEAR(a.checks.log_middle_px.x, 220.0, 1.0);  // the mask centroid
}

TEST(SanityChecks, GraspOffItsMaskAndMasksWithoutDepthFail) {
  LogScene s = MakeLogScene(0.04, 239.5, 200, 440);
  const GraspAnalysis off = AnalyseGrasp(s.frame, AcrossTheLog(100.0, 239.5), s.mask, {}, true);
  EXPECT_FALSE(off.passed);
  EXPECT_EQ(off.rejection, "grasp centre off its mask");
  s.frame.depth.setTo(std::nanf(""), s.mask);
  const GraspAnalysis no_depth =
      AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5), s.mask, {}, false);
  EXPECT_FALSE(no_depth.passed);  // no 3-D position: never passes, checks or not
  EXPECT_EQ(no_depth.rejection, "no valid depth on the mask");
  const GraspAnalysis empty = AnalyseGrasp(s.frame, AcrossTheLog(260.0, 239.5),
                                           cv::Mat(480, 640, CV_8U, cv::Scalar(0)), {}, true);
  EXPECT_EQ(empty.rejection, "empty mask");
}

}  // namespace
}  // namespace cranepick::detection
