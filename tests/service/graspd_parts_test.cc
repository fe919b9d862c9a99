// graspd's parts without DDS: configuration, frame sources, the overlay picture, the JSON reply.

#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "service/frame_source.h"
#include "service/graspd_config.h"
#include "service/overlay.h"
#include "service/reply_print.h"
#include "tests/messaging/messaging_test_support.h"
#include "tests/service/graspd_test_support.h"

namespace cranepick::service {
namespace {

using messaging::testing::MakeFrame;
using ::testing::HasSubstr;
using testing::TempDir;
using namespace std::chrono_literals;

TEST(GraspdConfig, ShippedConfigLoadsWithPathsFromItsDirectory) {
  const GraspdConfig config =
      LoadGraspdConfig(cranepick::testing::RepoFile("deploy/config/graspd.yaml"));
  EXPECT_EQ(config.domain, 0u);
  EXPECT_EQ(config.source, FrameSourceKind::kDds);
  EXPECT_EQ(config.model_dir, cranepick::testing::RepoFile("model/weights/default"));
  EXPECT_EQ(config.camera_file, cranepick::testing::RepoFile("deploy/config/camera.yaml"));
  EXPECT_EQ(config.max_frame_age, 1000ms);
  EXPECT_EQ(config.trim_when_idle, 1000ms);
  EXPECT_TRUE(config.large_buffers_in_heap);
  EXPECT_DOUBLE_EQ(config.pipeline.safety_margin_m, 0.02);
  EXPECT_DOUBLE_EQ(config.pipeline.covered_ring_m, 0.02);  // check 5 on
  EXPECT_DOUBLE_EQ(config.pipeline.max_centroid_offset_m, 0.35);
  EXPECT_DOUBLE_EQ(config.pipeline.max_centroid_moment_m3, 0.0007);
  EXPECT_DOUBLE_EQ(config.pipeline.landing_limit_below_top_diameters, 0.9);
  EXPECT_DOUBLE_EQ(config.pipeline.min_piece_fraction, 1.0);
  EXPECT_DOUBLE_EQ(config.pipeline.covered_band_diameters, 0.5);
  EXPECT_DOUBLE_EQ(config.pipeline.covered_free_near_grasp_m, 0.20);
  EXPECT_DOUBLE_EQ(config.pipeline.trace_tolerance_m, 0.02);
  EXPECT_DOUBLE_EQ(config.pipeline.max_log_length_m, 0.95);
  EXPECT_TRUE(config.pipeline.require_trace);
  EXPECT_TRUE(config.pipeline.trace_from_grasp);
  EXPECT_EQ(config.pipeline.convolution, detection::Convolution::kAuto);
  EXPECT_TRUE(config.pipeline.refine_masks);
  EXPECT_TRUE(config.pipeline.blocked_needs_foreground);
  EXPECT_DOUBLE_EQ(config.pipeline.footprint_tolerance_m, 0.02);
  EXPECT_DOUBLE_EQ(config.pipeline.footprint_width_m, 0.12);
  EXPECT_DOUBLE_EQ(config.pipeline.jaw_path_below_top_diameters, 0.5);
  EXPECT_DOUBLE_EQ(config.pipeline.jaw_path_below_top_m, 0.0125);
  EXPECT_DOUBLE_EQ(config.pipeline.jaw_path_beyond_tip_m, 0.0125);
  EXPECT_TRUE(config.pipeline.covered_top_along_log);
  EXPECT_DOUBLE_EQ(config.pipeline.covered_load_length_m, 1.0);
  EXPECT_DOUBLE_EQ(config.pipeline.wood_density_kg_m3, 800.0);
  EXPECT_DOUBLE_EQ(config.pipeline.max_load_moment_nm, 2.0);
  EXPECT_TRUE(std::filesystem::exists(config.model_dir / "manifest.json"));
}

TEST(GraspdConfig, AConfigFromBeforeTheMemorySectionLoadsWithItsDefault) {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/graspd.yaml"));
  const std::size_t at = text.find("\nmemory:");
  ASSERT_NE(at, std::string::npos);
  text.resize(at + 1);  // the section is the file's last
  const GraspdConfig kept = ParseGraspdConfig(ConfigNode::Parse(text, "graspd.yaml"), "/etc");
  EXPECT_EQ(kept.trim_when_idle, 1000ms);
  EXPECT_TRUE(kept.large_buffers_in_heap);
  const GraspdConfig never = ParseGraspdConfig(
      ConfigNode::Parse(text + "memory:\n  trim_when_idle_s: 0\n", "graspd.yaml"), "/etc");
  EXPECT_EQ(never.trim_when_idle, 0ms);
  EXPECT_TRUE(never.large_buffers_in_heap);
  const GraspdConfig glibc = ParseGraspdConfig(
      ConfigNode::Parse(text + "memory:\n  trim_when_idle_s: 1\n  large_buffers_in_heap: false\n",
                        "graspd.yaml"),
      "/etc");
  EXPECT_FALSE(glibc.large_buffers_in_heap);
}

TEST(GraspdConfig, ErrorsNameFileKeyAndProblem) {
  const std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/graspd.yaml"));
  const auto error = [&](const std::string& from, const std::string& to) {
    std::string changed = text;
    const std::size_t at = changed.find(from);
    if (at == std::string::npos) return std::string("'") + from + "' not in the config";
    changed.replace(at, from.size(), to);
    try {
      ParseGraspdConfig(ConfigNode::Parse(changed, "graspd.yaml"), "/etc/cranepick");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(error("source: dds", "source: camera"),
              HasSubstr("graspd.yaml: frames.source: 'camera' is not one of dds, files, inline"));
  EXPECT_THAT(error("source: dds", "source: files"), HasSubstr("frames.directory: is missing"));
  EXPECT_THAT(error("domain: 0", "domain: 300"), HasSubstr("graspd.yaml: dds.domain:"));
  EXPECT_THAT(error("max_age_s: 1.0", "max_age_s: -1"), HasSubstr("frames.max_age_s:"));
  EXPECT_THAT(error("threads: 0", "threads: 0\n  typo: 1"), HasSubstr("model.typo"));
  EXPECT_THAT(error("covered_ring_m: 0.02", "covered_ring_m: -0.02"),
              HasSubstr("graspd.yaml: checks.covered_ring_m:"));
  EXPECT_THAT(error("min_piece_fraction: 1.0", "min_piece_fraction: 2"),
              HasSubstr("checks.min_piece_fraction:"));
  // The pipeline takes [0, 1]: the config refuses more, naming its key.
  EXPECT_THAT(
      error("landing_limit_below_top_diameters: 0.9", "landing_limit_below_top_diameters: 1.5"),
      HasSubstr("checks.landing_limit_below_top_diameters:"));
  EXPECT_THAT(error("trace_tolerance_m: 0.02", "trace_tolerance_m: -1"),
              HasSubstr("checks.trace_tolerance_m:"));
  EXPECT_THAT(error("max_centroid_moment_m3: 0.0007", "max_centroid_moment_m3: 2"),
              HasSubstr("checks.max_centroid_moment_m3:"));
  EXPECT_THAT(error("covered_band_diameters: 0.5", "covered_band_diameters: nan"),
              HasSubstr("checks.covered_band_diameters:"));
  EXPECT_THAT(error("require_trace: true", "require_trace: yes"),
              HasSubstr("graspd.yaml: checks.require_trace: must be true or false"));
  EXPECT_THAT(error("trace_from_grasp: true", "trace_from_grasp: 1"),
              HasSubstr("graspd.yaml: checks.trace_from_grasp: must be true or false"));
  EXPECT_THAT(error("blocked_needs_foreground: true", "blocked_needs_foreground: 2"),
              HasSubstr("graspd.yaml: checks.blocked_needs_foreground: must be true or false"));
  EXPECT_THAT(error("footprint_width_m: 0.12", "footprint_width_m: -0.1"),
              HasSubstr("graspd.yaml: checks.footprint_width_m"));
  EXPECT_THAT(
      error("footprint_width_m: 0.12", "footprint_width_m: 0.12\n  landing_limit_below_top_m: 0.6"),
      HasSubstr("graspd.yaml: checks.landing_limit_below_top_m: must lie in [0, 0.5]"));
  EXPECT_THAT(error("jaw_path_below_top_diameters: 0.5", "jaw_path_below_top_diameters: 3"),
              HasSubstr("graspd.yaml: checks.jaw_path_below_top_diameters: must lie in [0, 2]"));
  EXPECT_THAT(error("jaw_path_beyond_tip_m: 0.0125", "jaw_path_beyond_tip_m: -0.01"),
              HasSubstr("graspd.yaml: checks.jaw_path_beyond_tip_m"));
  EXPECT_THAT(error("covered_top_along_log: true", "covered_top_along_log: 0"),
              HasSubstr("graspd.yaml: checks.covered_top_along_log: must be true or false"));
  EXPECT_THAT(error("wood_density_kg_m3: 800", "wood_density_kg_m3: 0"),
              HasSubstr("graspd.yaml: checks.wood_density_kg_m3: must lie in [100, 1500]"));
  EXPECT_THAT(error("max_load_moment_nm: 2.0", "max_load_moment_nm: -2"),
              HasSubstr("graspd.yaml: checks.max_load_moment_nm"));
  EXPECT_THAT(error("covered_load_length_m: 1.0", "covered_load_length_m: 1e9"),
              HasSubstr("graspd.yaml: checks.covered_load_length_m"));
  EXPECT_THAT(
      error("convolution: auto", "convolution: avx512"),
      HasSubstr("graspd.yaml: model.convolution: 'avx512' is not one of auto, opencv, fast"));
  EXPECT_THAT(error("refine_masks: true", "refine_masks: off"),
              HasSubstr("graspd.yaml: model.refine_masks: must be true or false"));
  EXPECT_THAT(error("large_buffers_in_heap: true", "large_buffers_in_heap: yes please"),
              HasSubstr("graspd.yaml: memory.large_buffers_in_heap: must be true or false"));
  EXPECT_THAT(error("stuck_after_s: 60", "stuck_after_s: 2"),
              HasSubstr("graspd.yaml: watchdog.stuck_after_s: must be longer than frames.wait_s "
                        "(2000 ms)"));
  EXPECT_THAT(error("max_stamp_skew_s: 5.0", "max_stamp_skew_s: -1"),
              HasSubstr("graspd.yaml: frames.max_stamp_skew_s:"));
  EXPECT_THAT(error("trim_when_idle_s: 1", "trim_when_idle_s: -1"),
              HasSubstr("graspd.yaml: memory.trim_when_idle_s:"));
  const auto convolution = [&](const std::string& value) {
    std::string changed = text;
    changed.replace(changed.find("convolution: auto"), 17, "convolution: " + value);
    return ParseGraspdConfig(ConfigNode::Parse(changed, "graspd.yaml"), "/etc/cranepick")
        .pipeline.convolution;
  };
  EXPECT_EQ(convolution("opencv"), detection::Convolution::kOpenCV);
  EXPECT_EQ(convolution("fast"), detection::Convolution::kFast);
  // The keys added with check 5 are optional: a config without them keeps the defaults.
  std::string older = text;
  for (const char* key : {"  covered_ring_m: 0.02",
                          "  landing_zone_gap_m: 0.01",
                          "  trace_tolerance_m: 0.02",
                          "  max_centroid_moment_m3: 0.0007",
                          "  covered_band_diameters: 0.5",
                          "  covered_free_near_grasp_m: 0.20",
                          "  require_trace: true",
                          "  trace_from_grasp: true",
                          "  convolution: auto",
                          "  frame_id: zed-ceiling",
                          "  max_stamp_skew_s: 5.0",
                          "  refine_masks: true",
                          "  blocked_needs_foreground: true",
                          "  footprint_tolerance_m: 0.02",
                          "  footprint_width_m: 0.12",
                          "  jaw_path_below_top_diameters: 0.5",
                          "  jaw_path_beyond_tip_m: 0.0125",
                          "  jaw_path_below_top_m: 0.0125",
                          "  covered_top_along_log: true",
                          "  covered_load_length_m: 1.0",
                          "  wood_density_kg_m3: 800",
                          "  max_load_moment_nm: 2.0"}) {
    const std::size_t at = older.find(key);
    ASSERT_NE(at, std::string::npos) << key;
    older.erase(at, older.find('\n', at) + 1 - at);
  }
  const GraspdConfig defaults =
      ParseGraspdConfig(ConfigNode::Parse(older, "graspd.yaml"), "/etc/cranepick");
  EXPECT_DOUBLE_EQ(defaults.pipeline.covered_ring_m, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.landing_zone_gap_m, 0.01);
  EXPECT_DOUBLE_EQ(defaults.pipeline.trace_tolerance_m, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.max_centroid_moment_m3, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.covered_band_diameters, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.covered_free_near_grasp_m, 0.0);
  EXPECT_FALSE(defaults.pipeline.require_trace);
  EXPECT_FALSE(defaults.pipeline.trace_from_grasp);
  EXPECT_EQ(defaults.pipeline.convolution, detection::Convolution::kAuto);
  EXPECT_TRUE(defaults.pipeline.refine_masks) << "without the key: as the model ships";
  EXPECT_FALSE(defaults.pipeline.blocked_needs_foreground);
  EXPECT_DOUBLE_EQ(defaults.pipeline.footprint_tolerance_m, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.jaw_path_below_top_diameters, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.footprint_width_m, 0.0);
  EXPECT_FALSE(defaults.pipeline.covered_top_along_log);
  EXPECT_DOUBLE_EQ(defaults.pipeline.covered_load_length_m, 0.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.wood_density_kg_m3, 800.0);
  EXPECT_DOUBLE_EQ(defaults.pipeline.max_load_moment_nm, 0.0);
  EXPECT_EQ(defaults.frame_id, "");
  EXPECT_EQ(defaults.max_stamp_skew.count(), 0);
  EXPECT_EQ(ParseFrameSourceKind("inline"), FrameSourceKind::kInline);
  EXPECT_THROW(ParseFrameSourceKind("dds "), std::invalid_argument);
}

TEST(FrameSources, CameraFramesFromAnotherCameraOrFarFromTheClockAreRefused) {
  detection::RgbdFrame frame;
  frame.frame_id = "zed-ceiling";
  frame.stamp_s = 1000.0;
  EXPECT_FALSE(CheckCameraFrame(frame, "zed-ceiling", 5000ms, 1004.9));
  EXPECT_FALSE(CheckCameraFrame(frame, "", 0ms, 1.0e9)) << "no checks configured";
  const std::optional<FrameRefusal> other = CheckCameraFrame(frame, "zed-2", 0ms, 0.0);
  ASSERT_TRUE(other);
  EXPECT_STREQ(other->check, "frames.frame_id");
  EXPECT_EQ(other->reason, "frame from camera 'zed-ceiling', not from 'zed-2' (frames.frame_id)");
  const std::optional<FrameRefusal> old = CheckCameraFrame(frame, "zed-ceiling", 5000ms, 1005.5);
  ASSERT_TRUE(old);
  EXPECT_STREQ(old->check, "frames.max_stamp_skew_s");
  EXPECT_THAT(old->reason, HasSubstr("frame stamped 1000.000 s, behind graspd's clock by more "
                                     "than 5.000 s"));
  const std::optional<FrameRefusal> ahead = CheckCameraFrame(frame, "", 5000ms, 990.0);
  ASSERT_TRUE(ahead);
  EXPECT_THAT(ahead->reason, HasSubstr("ahead of graspd's clock"));
  frame.stamp_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(CheckCameraFrame(frame, "", 5000ms, 990.0)) << "a NaN stamp is never fresh";
}

TEST(FrameSources, LatestFrameIsUsedWhileFreshAndRefusedWhenStale) {
  LatestFrameSource source(50ms, 0ms);
  try {
    source.Next();
    ADD_FAILURE() << "a frame before any arrived";
  } catch (const NoFrameError& e) {
    EXPECT_THAT(e.what(), HasSubstr("none has arrived since graspd started"));
  }
  source.Offer(MakeFrame(8, 6, 1));
  EXPECT_DOUBLE_EQ(source.Next().stamp_s, 1001.0);
  EXPECT_EQ(source.NewestStamp(), 1001.0);
  std::this_thread::sleep_for(100ms);  // older than max_age now, whatever the machine's load
  EXPECT_THROW(source.Next(), NoFrameError);

  source.OfferError("camera frame: colour_encoding 'rgb8' is not bgr8");
  try {
    source.Next();
    ADD_FAILURE() << "a bad newest frame accepted";
  } catch (const detection::FrameError& e) {
    EXPECT_THAT(e.what(), HasSubstr("rgb8"));
  }
  source.Offer(MakeFrame(8, 6, 2));
  EXPECT_DOUBLE_EQ(source.Next().stamp_s, 1002.0) << "a good frame replaces the bad one";
}

TEST(FrameSources, TheReplacedFrameBecomesTheSpareToDecodeTheNextInto) {
  LatestFrameSource source(10s, 0ms);
  EXPECT_TRUE(source.TakeSpare().bgr.empty()) << "no spare before two frames arrived";
  source.Offer(MakeFrame(8, 6, 1));
  EXPECT_TRUE(source.TakeSpare().bgr.empty());
  detection::RgbdFrame second = MakeFrame(8, 6, 2);
  source.Offer(second);
  detection::RgbdFrame spare = source.TakeSpare();
  EXPECT_DOUBLE_EQ(spare.stamp_s, 1001.0) << "the spare is the frame the second replaced";
  EXPECT_DOUBLE_EQ(source.Next().stamp_s, 1002.0);
  EXPECT_TRUE(source.TakeSpare().bgr.empty()) << "handed out once";
  const uchar* const buffer = spare.bgr.data;
  source.KeepSpare(std::move(spare));
  EXPECT_EQ(source.TakeSpare().bgr.data, buffer) << "kept when nothing was offered";
}

TEST(FrameSources, LatestFrameWaitsForAFrameThatArrives) {
  LatestFrameSource source(10s, 30s);
  std::thread camera([&] {
    std::this_thread::sleep_for(50ms);
    source.Offer(MakeFrame(8, 6, 3));
  });
  EXPECT_DOUBLE_EQ(source.Next().stamp_s, 1003.0);
  camera.join();
  source.Stop();
  LatestFrameSource stopped(10s, 30s);
  stopped.Stop();
  EXPECT_THROW(stopped.Next(), NoFrameError);
}

TEST(FrameSources, FilesSourceCyclesThroughADatasetWithItsCameras) {
  TempDir dir;
  const testing::ProcessResult dataset = testing::RunProcess(
      cranepick::testing::BinDir() / "crane-sim",
      {"dataset", "--out", (dir / "data").string(), "--scenes", "2", "--seed", "3", "--camera",
       cranepick::testing::RepoFile("deploy/config/camera.yaml").string(), "--sequencer",
       cranepick::testing::RepoFile("deploy/config/sequencer.yaml").string(), "--width", "320",
       "--height", "240"},
      dir / "dataset.log");
  ASSERT_EQ(dataset.exit_code, 0) << dataset.output;
  FileFrameSource source(dir / "data", {});
  ASSERT_EQ(source.size(), 2u);
  const detection::RgbdFrame first = source.Next();
  EXPECT_EQ(first.bgr.cols, 320);
  EXPECT_EQ(first.intrinsics.width, 320);
  EXPECT_NEAR(first.intrinsics.fx, 265.0, 1e-9) << "the scene's own (resized) camera";
  EXPECT_NEAR(first.X_WC.translation().z(), 1.70, 1e-9);
  EXPECT_EQ(first.frame_id, "zed-ceiling");
  int valid = 0;
  for (int r = 0; r < first.depth.rows; ++r) {
    for (int c = 0; c < first.depth.cols; ++c)
      valid += std::isnan(first.depth.at<float>(r, c)) ? 0 : 1;
  }
  EXPECT_GT(valid, 320 * 240 / 2);
  const cv::Mat mm =
      cv::imread((dir / "data" / "depth" / "scene_000000.png").string(), cv::IMREAD_UNCHANGED);
  cv::Mat expected;
  mm.convertTo(expected, CV_32F, 1e-3);
  const cv::Mat with_depth = mm > 0;
  EXPECT_EQ(cv::countNonZero(with_depth), valid) << "0 mm is no depth (NaN)";
  EXPECT_LT(cv::norm(first.depth, expected, cv::NORM_INF, with_depth), 1e-6);
  const detection::RgbdFrame second = source.Next();
  EXPECT_GT(cv::norm(first.bgr, second.bgr, cv::NORM_L1), 0.0) << "the other scene";
  EXPECT_EQ(cv::norm(source.Next().bgr, first.bgr, cv::NORM_INF), 0.0) << "and round again";

  // A colour image where the depth should be: refused, naming the file.
  std::filesystem::copy_file(dir / "data" / "rgb" / "scene_000001.png",
                             dir / "data" / "depth" / "scene_000001.png",
                             std::filesystem::copy_options::overwrite_existing);
  try {
    source.Next();
    ADD_FAILURE() << "an 8-bit colour depth image accepted";
  } catch (const detection::FrameError& e) {
    EXPECT_THAT(e.what(), HasSubstr("depth/scene_000001.png: depth must be a 16-bit"));
  }
  EXPECT_THROW(FileFrameSource(dir / "empty", {}), std::runtime_error);
  InlineOnlySource inline_only;
  EXPECT_THROW(inline_only.Next(), NoFrameError);
}

messaging::DetectReply TwoLogReply(cv::Size size) {
  messaging::DetectReply reply;
  reply.status = messaging::DetectStatus::kOk;
  reply.model_id = "default";
  for (int i = 0; i < 3; ++i) {
    detection::Candidate c;
    c.score = 0.9 - 0.1 * i;
    c.passed = i != 1;  // the second is rejected; the first is selected
    c.rect = {40.0 + 80.0 * (i == 2), 30.0, 20.0, 8.0, 0.0};
    c.mask = cv::Mat(size, CV_8UC1, cv::Scalar(0));
    cv::rectangle(c.mask, cv::Rect(30 + 80 * (i == 2), 10, 21, 41), cv::Scalar(255), -1);
    reply.candidates.push_back(c);
  }
  return reply;
}

TEST(Overlay, SelectedInstanceBlueOthersRedGraspsInThePapersColours) {
  const cv::Mat grey(60, 160, CV_8UC3, cv::Scalar(100, 100, 100));
  const cv::Mat picture = DrawDetections(grey, TwoLogReply(grey.size()));
  ASSERT_EQ(picture.size(), grey.size());
  const auto at = [&](int x, int y) { return picture.at<cv::Vec3b>(y, x); };
  // The selected log (candidates 0 and 1 share it): blue tint away from the drawn grasp.
  EXPECT_GT(at(35, 48)[0], at(35, 48)[2] + 50);
  // The other log: red tint.
  EXPECT_GT(at(115, 48)[2], at(115, 48)[0] + 50);
  // Grasp centres green; an opening line (p0 → p1 at y = 30 − h/2) red; a jaw plate blue.
  EXPECT_GT(at(40, 30)[1], at(40, 30)[0] + 50);
  EXPECT_GT(at(120, 30)[1], at(120, 30)[2] + 50);
  EXPECT_GT(at(44, 26)[2], at(44, 26)[1] + 50);
  EXPECT_GT(at(50, 30)[0], at(50, 30)[1] + 50);
  // Background untouched.
  EXPECT_EQ(at(150, 5), cv::Vec3b(100, 100, 100));
  EXPECT_THROW(DrawDetections(cv::Mat(60, 160, CV_8UC1), TwoLogReply(grey.size())),
               std::invalid_argument);
  EXPECT_THROW(DrawDetections(cv::Mat(30, 30, CV_8UC3), TwoLogReply(grey.size())),
               std::invalid_argument);
}

TEST(ReplyPrint, JsonCarriesEveryFieldInUnitsForPeople) {
  messaging::DetectReply reply = TwoLogReply({160, 60});
  reply.guid = 12;
  reply.seq = 3;
  reply.candidates[0].rect.theta = M_PI / 2;
  reply.candidates[0].yaw_W = -M_PI / 4;
  reply.timing.pipeline.total_ms = 123.0;
  const nlohmann::json json = ReplyJson(reply);
  EXPECT_EQ(json.at("status"), "OK");
  EXPECT_EQ(json.at("guid"), 12u);
  EXPECT_EQ(json.at("seq"), 3);
  EXPECT_DOUBLE_EQ(json.at("timing_ms").at("pipeline").get<double>(), 123.0);
  ASSERT_EQ(json.at("candidates").size(), 3u);
  const nlohmann::json& c = json.at("candidates")[0];
  EXPECT_DOUBLE_EQ(c.at("rect").at("theta_deg").get<double>(), 90.0);
  EXPECT_DOUBLE_EQ(c.at("yaw_W_deg").get<double>(), -45.0);
  EXPECT_EQ(c.at("mask").at("pixels"), 21 * 41);
  EXPECT_EQ(c.at("mask").at("bbox_px"), nlohmann::json({30, 10, 21, 41}));
  EXPECT_FALSE(json.at("candidates")[1].at("passed").get<bool>());
  const std::string text = ReplyText(reply);
  EXPECT_THAT(text, HasSubstr("OK: "));
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 5) << "summary, header, 3 candidates";
}

}  // namespace
}  // namespace cranepick::service
