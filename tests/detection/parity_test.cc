// On fixture scenes the C++ pipeline's grasps match the Python reference
// inference (model/cranepick_model/infer.py on the same exported graphs through OpenCV DNN),
// centre within 1 px, angle bin equal, score within 1e-3, masks with IoU >= 0.99. The reference
// runs at test time, so it always sees the weights the runtime loads.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "common/temp_dir.h"
#include "detection/pipeline.h"
#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

namespace fs = std::filesystem;
using cranepick::testing::ChildProcess;
using testing::DefaultModel;
using testing::ReadJson;
using testing::RepoFile;

/// The reference's detections: infer.py's JSON and its mask PNGs.
struct Reference {
  nlohmann::json detections;
  std::vector<cv::Mat> masks;
};

Reference RunReference(const fs::path& rgb, const fs::path& depth, const fs::path& scratch) {
  const fs::path out = scratch / "reference.json";
  const fs::path masks = scratch / "masks";
  const fs::path log = scratch / "infer.log";
  const std::string command = "cd '" + RepoFile("model").string() +
                              "' && exec /usr/bin/python3 -m cranepick_model.infer --weights '" +
                              DefaultModel().string() + "' --rgb '" + rgb.string() + "' --depth '" +
                              depth.string() + "' --out '" + out.string() + "' --masks '" +
                              masks.string() + "'";
  ChildProcess python("/bin/sh", {"-c", command}, log);
  const int status = python.Wait();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("infer.py failed: " + cranepick::testing::ReadFile(log));
  }
  Reference ref;
  ref.detections = ReadJson(out);
  for (std::size_t i = 0;; ++i) {
    const fs::path mask = masks / ("mask_" + std::to_string(i) + ".png");
    if (!fs::exists(mask)) break;
    ref.masks.push_back(cv::imread(mask.string(), cv::IMREAD_GRAYSCALE));
  }
  return ref;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero((a != 0) & (b != 0));
  const int uni = cv::countNonZero((a != 0) | (b != 0));
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

/// Runs both pipelines on `frame` (whose files are `rgb`, `depth`) and compares them; returns
/// the number of grasps.
std::size_t ExpectParity(Pipeline& pipeline, const RgbdFrame& frame, const fs::path& rgb,
                         const fs::path& depth) {
  const TempDir scratch("cranepick-parity");
  const Reference ref = RunReference(rgb, depth, scratch.path());
  const ModelManifest manifest = LoadManifest(DefaultModel() / "manifest.json");

  DetectOptions options;
  options.max_candidates = 1 << 20;  // every grasp the model keeps masks for
  options.sanity_checks = false;
  options.return_masks = true;
  const DetectionResult result = pipeline.Detect(frame, options);

  const nlohmann::json& grasps = ref.detections.at("grasps");
  const std::size_t expected =
      std::min(grasps.size(), static_cast<std::size_t>(manifest.max_masks_per_image));
  EXPECT_EQ(result.candidates.size(), expected);
  EXPECT_EQ(ref.masks.size(), expected);
  EXPECT_NEAR(result.foreground_fraction, ref.detections.at("foreground_fraction").get<double>(),
              1e-3);

  // Pair each reference grasp with an unpaired C++ candidate of the same bin, centre within
  // 1 px and score within 1e-3 (scores that tie to 1e-3 may come in either order).
  std::vector<bool> used(result.candidates.size(), false);
  double worst_centre = 0.0;
  double worst_score = 0.0;
  double worst_iou = 1.0;
  for (std::size_t i = 0; i < expected; ++i) {
    const nlohmann::json& g = grasps[i];
    const double x = g.at("x").get<double>();
    const double y = g.at("y").get<double>();
    const double score = g.at("score").get<double>();
    const int bin =
        static_cast<int>(std::floor(g.at("theta_deg").get<double>() / manifest.bin_deg));
    std::size_t match = result.candidates.size();
    for (std::size_t k = 0; k < result.candidates.size(); ++k) {
      const Candidate& c = result.candidates[k];
      if (!used[k] && c.angle_bin == bin && std::hypot(c.rect.x - x, c.rect.y - y) <= 1.0 &&
          std::abs(c.score - score) <= 1e-3) {
        match = k;
        break;
      }
    }
    if (match == result.candidates.size()) {
      ADD_FAILURE() << frame.frame_id << ": reference grasp " << i << " (x " << x << ", y " << y
                    << ", bin " << bin << ", score " << score << ") has no C++ twin";
      continue;
    }
    used[match] = true;
    const Candidate& c = result.candidates[match];
    worst_centre = std::max(worst_centre, std::hypot(c.rect.x - x, c.rect.y - y));
    worst_score = std::max(worst_score, std::abs(c.score - score));
    EXPECT_NEAR(c.rect.w, g.at("w").get<double>(), 1.0) << "grasp " << i;
    EXPECT_NEAR(c.rect.h, g.at("h").get<double>(), 1.0) << "grasp " << i;
    if (i < ref.masks.size()) {
      if (c.mask.size() != ref.masks[i].size()) {
        ADD_FAILURE() << frame.frame_id << ": mask of grasp " << i << " has another size";
        continue;
      }
      const double iou = MaskIoU(c.mask, ref.masks[i]);
      worst_iou = std::min(worst_iou, iou);
      EXPECT_GE(iou, 0.99) << frame.frame_id << ": mask of grasp " << i;
    }
  }
  std::printf("parity %s: grasps=%zu worst_centre_px=%.2e worst_score=%.2e worst_mask_iou=%.5f\n",
              frame.frame_id.c_str(), expected, worst_centre, worst_score, worst_iou);
  return expected;
}

Pipeline& SharedPipeline() {
  static Pipeline pipeline(DefaultModel());
  return pipeline;
}

class ParityOnFixture : public ::testing::TestWithParam<std::string> {};

TEST_P(ParityOnFixture, GraspsAndMasksMatchTheReference) {
  const fs::path dir = RepoFile("tests/data/detection") / GetParam();
  const RgbdFrame frame = testing::LoadFixtureFrame(dir);
  const std::size_t grasps =
      ExpectParity(SharedPipeline(), frame, dir / "rgb.jpg", dir / "depth.png");
  // A pile of logs: the shipped model finds grasps on it (a model that finds none would make
  // this comparison empty).
  EXPECT_GT(grasps, 0u);
}

INSTANTIATE_TEST_SUITE_P(Scenes, ParityOnFixture,
                         ::testing::Values("scene_seed11_320x240", "scene_seed12_480x360"));

TEST(Parity, EmptySceneGivesNoGraspsInBoth) {
  // The floor alone, as a uniform grey image 1.7 m away.
  const TempDir files("cranepick-parity");
  RgbdFrame frame;
  frame.bgr = cv::Mat(240, 320, CV_8UC3, cv::Scalar(110, 110, 110));
  frame.depth = cv::Mat(240, 320, CV_32F, cv::Scalar(1.7f));
  frame.intrinsics = {265.0, 265.0, 159.5, 119.5, 320, 240};
  frame.frame_id = "empty";
  ASSERT_TRUE(cv::imwrite((files.path() / "rgb.png").string(), frame.bgr));
  ASSERT_TRUE(cv::imwrite((files.path() / "depth.png").string(),
                          cv::Mat(240, 320, CV_16U, cv::Scalar(1700))));
  EXPECT_EQ(
      ExpectParity(SharedPipeline(), frame, files.path() / "rgb.png", files.path() / "depth.png"),
      0u);
}

}  // namespace
}  // namespace cranepick::detection
