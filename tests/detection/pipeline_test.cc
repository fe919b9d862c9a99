// The pipeline as graspd uses it: manifest and model refusals, bad frames, options, the checks
// and 3-D on a fixture scene, and a per-stage timing print (no timed assertion).

#include "detection/pipeline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "common/temp_dir.h"
#include "detection/fast_convolution.h"
#include "detection/manifest.h"
#include "tests/detection/detection_test_support.h"

namespace cranepick::detection {
namespace {

namespace fs = std::filesystem;
using testing::DefaultModel;
using testing::LoadFixtureFrame;
using testing::ManifestError;
using testing::ReadJson;
using testing::RepoFile;

Pipeline& SharedPipeline() {
  static Pipeline pipeline(DefaultModel());
  return pipeline;
}

/// Every candidate of a frame, the checks' verdicts left out, each with its mask.
DetectOptions EveryCandidateWithItsMask() {
  DetectOptions options;
  options.max_candidates = 100;
  options.sanity_checks = false;
  options.return_masks = true;
  return options;
}

const RgbdFrame& Scene() {
  static const RgbdFrame frame =
      LoadFixtureFrame(RepoFile("tests/data/detection/scene_seed12_480x360"));
  return frame;
}

/// A model directory in a scratch folder: the shipped graphs (linked) and an edited manifest.
class EditedModel {
 public:
  explicit EditedModel(const std::function<void(nlohmann::json&)>& edit) : dir_("cranepick-model") {
    for (const char* graph : {"trunk.onnx", "grasp_head.onnx", "instance_head.onnx",
                              "instance_shared.onnx", "instance_tail.onnx", "refine_features.onnx",
                              "refine_points.onnx", "refine_foreground.onnx"}) {
      fs::create_symlink(DefaultModel() / graph, dir_ / graph);
    }
    nlohmann::json manifest = ReadJson(DefaultModel() / "manifest.json");
    edit(manifest);
    std::ofstream(dir_ / "manifest.json") << manifest.dump();
  }
  const fs::path& dir() const { return dir_.path(); }

 private:
  TempDir dir_;
};

TEST(Manifest, ReadsTheShippedModel) {
  const ModelManifest m = LoadManifest(DefaultModel() / "manifest.json");
  const nlohmann::json j = ReadJson(DefaultModel() / "manifest.json");
  EXPECT_EQ(m.name, j.at("name").get<std::string>());
  EXPECT_EQ(m.input_width, j.at("input").at("width").get<int>());
  EXPECT_EQ(m.num_classes, m.num_bins + 1);
  EXPECT_EQ(m.cell_anchors.size(), m.anchor_levels.size());
  EXPECT_EQ(m.coordconv_variant, j.at("instance").at("coordconv").at("variant").get<std::string>());
  EXPECT_FLOAT_EQ(m.score_threshold, j.at("roi").at("score_threshold").get<float>());
}

TEST(Manifest, RefusesWhatItDoesNotUnderstand) {
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["format"] = "cranepick-model/2"; }),
            "weights/x/manifest.json: format: unknown manifest format 'cranepick-model/2' (this "
            "runtime reads 'cranepick-model/1')");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m.erase("format"); }),
            "weights/x/manifest.json: format: missing");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["roi"].erase("nms_iou"); }),
            "weights/x/manifest.json: roi.nms_iou: missing");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["rpn"]["pre_nms_top_n"] = "500"; }),
            "weights/x/manifest.json: rpn.pre_nms_top_n: must be an integer, got \"500\"");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) {
              m["input"]["mean"] = {0.4, 0.5};
            }),
            "weights/x/manifest.json: input.mean: must be a list of 3 numbers, got [0.4,0.5]");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["roi"]["score_threshold"] = 1.5; }),
            "weights/x/manifest.json: roi.score_threshold: 1.5 is outside [0, 1]");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["input"]["channel_order"] = "BGRA"; }),
            "weights/x/manifest.json: input.channel_order: must be BGR or RGB, got BGRA");
  EXPECT_EQ(
      ManifestError([](nlohmann::json& m) { m["instance"]["coordconv"]["variant"] = "polar"; }),
      "weights/x/manifest.json: instance.coordconv.variant: unknown CoordConv variant 'polar'");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["roi"]["num_classes"] = 37; }),
            "weights/x/manifest.json: angles.num_bins: must be roi.num_classes - 1 (36)");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) {
              m["anchors"]["cell_anchors"]["p3"][0] = {1, 2, 3};
            }),
            "weights/x/manifest.json: anchors.cell_anchors.p3[0]: must be a box of 4 numbers");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["graphs"]["trunk"]["outputs"].erase(0); }),
            "weights/x/manifest.json: graphs.trunk.outputs: lacks 'p2'");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["roi"]["aligned"] = 1; }),
            "weights/x/manifest.json: roi.aligned: must be true or false, got 1");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m = nlohmann::json::array(); }),
            "weights/x/manifest.json: not a JSON object");
  EXPECT_THROW(ParseManifest("{\"format\": ", "m.json"), ModelError);
  // A number beyond a double is nlohmann's out_of_range, not a parse_error (manifest-fuzz found
  // it escaping): still unreadable JSON, said so.
  try {
    ParseManifest("{\"format\": \"cranepick-model/1\", \"input\": {\"width\": 1E400}}", "m.json");
    ADD_FAILURE() << "1E400 accepted";
  } catch (const ModelError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("m.json: not valid JSON: ", 0), 0u) << what;
    EXPECT_NE(what.find("number overflow"), std::string::npos) << what;
  }
}

/// The first manifest layout: the instance head as one graph, no instance_shared/instance_tail.
void UseTheWholeInstanceHead(nlohmann::json& m) {
  m["graphs"].erase("instance_shared");
  m["graphs"].erase("instance_tail");
}

TEST(Manifest, ReadsBothInstanceHeadLayouts) {
  const ModelManifest split = LoadManifest(DefaultModel() / "manifest.json");
  EXPECT_TRUE(split.instance_split);
  EXPECT_EQ(split.instance_shared_file, "instance_shared.onnx");
  EXPECT_EQ(split.instance_head_file, "instance_tail.onnx");
  EXPECT_EQ(split.instance_context_input, "instance_shared");
  EXPECT_EQ(split.instance_shared_channels, 32);
  nlohmann::json old = ReadJson(DefaultModel() / "manifest.json");
  UseTheWholeInstanceHead(old);
  const ModelManifest whole = ParseManifest(old.dump(), "old/manifest.json");
  EXPECT_FALSE(whole.instance_split);
  EXPECT_EQ(whole.instance_head_file, "instance_head.onnx");
  EXPECT_EQ(whole.instance_context_input, "seg_features");
  EXPECT_TRUE(whole.instance_shared_file.empty());
}

TEST(Manifest, RefusesGraphsItDoesNotKnowAndHalfASplit) {
  EXPECT_EQ(ManifestError([](nlohmann::json& m) {
              m["graphs"]["instance_batched"] = {{"file", "instance_batched.onnx"}};
            }),
            "weights/x/manifest.json: graphs.instance_batched: unknown graph (this runtime runs "
            "trunk, grasp_head and either instance_head or instance_shared with instance_tail)");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) { m["graphs"].erase("instance_tail"); }),
            "weights/x/manifest.json: graphs.instance_tail: missing (the instance head split "
            "needs instance_shared and instance_tail)");
  EXPECT_EQ(ManifestError([](nlohmann::json& m) {
              m["graphs"]["instance_tail"]["inputs"]["instance_shared"][1] = 16;
            }),
            "weights/x/manifest.json: graphs.instance_tail.inputs.instance_shared: channels "
            "differ from graphs.instance_shared.output_shapes.instance_shared");
  EXPECT_EQ(ManifestError(
                [](nlohmann::json& m) { m["graphs"]["instance_shared"]["outputs"] = {"shared"}; }),
            "weights/x/manifest.json: graphs.instance_shared.outputs: lacks 'instance_shared'");
  // Without the split the whole head's entry is what is checked.
  EXPECT_EQ(ManifestError([](nlohmann::json& m) {
              UseTheWholeInstanceHead(m);
              m["graphs"]["instance_head"]["inputs"]["seg_features"][1] = 64;
            }),
            "weights/x/manifest.json: graphs.instance_head.inputs.seg_features: channels differ "
            "from segmentation.channels");
}

TEST(Manifest, FileErrorsNameTheFile) {
  try {
    LoadManifest("/nonexistent/manifest.json");
    FAIL() << "loaded a missing manifest";
  } catch (const ModelError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/manifest.json: cannot read the model manifest");
  }
}

TEST(PipelineModel, RefusesMissingGraphsAndGraphsThatDisagreeWithTheManifest) {
  EXPECT_THROW(Pipeline("/nonexistent/model"), ModelError);
  {
    const EditedModel model([](nlohmann::json& m) { m["graphs"]["trunk"]["file"] = "lost.onnx"; });
    try {
      Pipeline p(model.dir());
      FAIL() << "loaded a model without its trunk";
    } catch (const ModelError& e) {
      EXPECT_NE(
          std::string(e.what()).find("lost.onnx: graph file named in manifest.json is missing"),
          std::string::npos)
          << e.what();
    }
  }
  {
    const EditedModel model(
        [](nlohmann::json& m) { m["graphs"]["grasp_head"]["file"] = "manifest.json"; });
    try {
      Pipeline p(model.dir());
      FAIL() << "loaded JSON as an ONNX graph";
    } catch (const ModelError& e) {
      EXPECT_NE(std::string(e.what()).find("OpenCV DNN cannot load the graph"), std::string::npos)
          << e.what();
    }
  }
  {
    // Five anchors per cell where the graph's RPN has six: found at load, not on the first frame.
    const EditedModel model([](nlohmann::json& m) {
      for (auto& [level, anchors] : m["anchors"]["cell_anchors"].items()) anchors.erase(0);
    });
    try {
      Pipeline p(model.dir());
      FAIL() << "loaded a manifest whose anchors do not fit the RPN";
    } catch (const ModelError& e) {
      EXPECT_NE(std::string(e.what()).find("graphs.trunk: RPN outputs of p2"), std::string::npos)
          << e.what();
    }
  }
}

TEST(PipelineModel, BothInstanceHeadLayoutsGiveTheSameCandidates) {
  // The shipped manifest splits the instance head; the first layout runs instance_head.onnx whole.
  const EditedModel whole(UseTheWholeInstanceHead);
  Pipeline old_layout(whole.dir());
  const DetectOptions options = EveryCandidateWithItsMask();
  const DetectionResult a = SharedPipeline().Detect(Scene(), options);
  const DetectionResult b = old_layout.Detect(Scene(), options);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  ASSERT_GE(a.candidates.size(), 5u);
  for (std::size_t i = 0; i < a.candidates.size(); ++i) {
    const Candidate& x = a.candidates[i];
    const Candidate& y = b.candidates[i];
    EXPECT_EQ(x.score, y.score);
    EXPECT_EQ(x.rect.x, y.rect.x);
    EXPECT_EQ(x.rect.y, y.rect.y);
    const double intersection = cv::countNonZero(x.mask & y.mask);
    const double union_area = cv::countNonZero(x.mask | y.mask);
    EXPECT_GE(intersection / std::max(union_area, 1.0), 0.99) << "candidate " << i;
  }
}

TEST(PipelineModel, TheRefinerDecidesTheMasksAgainAndNothingElse) {
  // The shipped manifest refines its masks at camera resolution; without its refiner section
  // the same graphs give the coarse masks. Grasps, scores and order are the same either way.
  const EditedModel coarse_model([](nlohmann::json& m) { m.erase("refiner"); });
  Pipeline coarse(coarse_model.dir());
  const DetectOptions options = EveryCandidateWithItsMask();
  const DetectionResult refined = SharedPipeline().Detect(Scene(), options);
  const DetectionResult plain = coarse.Detect(Scene(), options);
  ASSERT_EQ(refined.candidates.size(), plain.candidates.size());
  ASSERT_GE(refined.candidates.size(), 5u);
  int changed = 0;
  for (std::size_t i = 0; i < refined.candidates.size(); ++i) {
    const Candidate& x = refined.candidates[i];
    const Candidate& y = plain.candidates[i];
    EXPECT_EQ(x.score, y.score);
    EXPECT_EQ(x.rect.x, y.rect.x);
    const double intersection = cv::countNonZero(x.mask & y.mask);
    const double union_area = std::max<double>(cv::countNonZero(x.mask | y.mask), 1.0);
    // Edges move by a few pixels; a mask is never replaced by another.
    EXPECT_GT(intersection / union_area, 0.5) << "candidate " << i;
    if (cv::countNonZero(x.mask != y.mask) > 0) ++changed;
  }
  EXPECT_GT(changed, static_cast<int>(refined.candidates.size()) / 2)
      << "the refiner changed almost no mask";
  EXPECT_TRUE(SharedPipeline().refines_masks());
  EXPECT_FALSE(coarse.refines_masks());

  // PipelineSettings::refine_masks off (graspd.yaml's model.refine_masks): the same coarse masks.
  PipelineSettings off;
  off.refine_masks = false;
  Pipeline without(DefaultModel(), off);
  EXPECT_FALSE(without.refines_masks());
  const DetectionResult unrefined = without.Detect(Scene(), options);
  ASSERT_EQ(unrefined.candidates.size(), plain.candidates.size());
  for (std::size_t i = 0; i < plain.candidates.size(); ++i) {
    EXPECT_EQ(cv::countNonZero(unrefined.candidates[i].mask != plain.candidates[i].mask), 0)
        << "candidate " << i;
  }
}

TEST(PipelineModel, TheLandingZonesAskTheFramesForegroundOnlyWithTheKey) {
  // The same candidates checked twice, as graspd.yaml checks them, with and without
  // blocked_needs_foreground: the pipeline hands the frame's (refined) foreground to check 4, which
  // then no longer counts the depth it alone sees above a zone's limit.
  PipelineSettings depth_only;
  depth_only.landing_limit_below_top_diameters = 0.9;
  depth_only.edge_smear_px = 4.0;
  PipelineSettings asks = depth_only;
  asks.blocked_needs_foreground = true;
  Pipeline a(DefaultModel(), depth_only);
  Pipeline b(DefaultModel(), asks);
  DetectOptions options;
  options.max_candidates = 100;
  options.return_masks = true;
  const DetectionResult without = a.Detect(Scene(), options);
  const DetectionResult with = b.Detect(Scene(), options);
  ASSERT_EQ(without.candidates.size(), with.candidates.size());
  const auto blocked = [](const DetectionResult& r) {
    int n = 0;
    for (const Candidate& c : r.candidates) n += c.rejection.find("blocked") != std::string::npos;
    return n;
  };
  int freed = 0;
  for (std::size_t i = 0; i < with.candidates.size(); ++i) {
    const Candidate& x = without.candidates[i];
    const Candidate& y = with.candidates[i];
    EXPECT_EQ(x.rect.x, y.rect.x) << "candidate " << i;
    // Asking the foreground never blocks a zone that the depth alone left free.
    if (x.rejection.find("blocked") == std::string::npos) {
      EXPECT_EQ(y.rejection.find("blocked"), std::string::npos) << "candidate " << i;
    } else if (y.rejection.find("blocked") == std::string::npos) {
      ++freed;
    }
  }
  std::printf("blocked zones: %d by depth alone, %d asking the foreground, %d freed\n",
              blocked(without), blocked(with), freed);
  EXPECT_GT(freed, 0) << "no zone on this pile was blocked only by what the image shows as floor";
}

TEST(PipelineModel, TheForegroundHeadDecidesTheForegroundAgainAndNothingElse) {
  // The shipped refiner decides the foreground again (refiner.foreground); without that part of
  // its section the masks are the same and the foreground the coarse one.
  ASSERT_TRUE(LoadManifest(DefaultModel() / "manifest.json").refine_foreground)
      << "the shipped refiner has a foreground head";
  const EditedModel without_head([](nlohmann::json& m) { m["refiner"].erase("foreground"); });
  Pipeline coarse_foreground(without_head.dir());
  const DetectOptions options = EveryCandidateWithItsMask();
  const DetectionResult refined = SharedPipeline().Detect(Scene(), options);
  const DetectionResult coarse = coarse_foreground.Detect(Scene(), options);
  ASSERT_EQ(refined.candidates.size(), coarse.candidates.size());
  for (std::size_t i = 0; i < refined.candidates.size(); ++i) {
    EXPECT_EQ(cv::countNonZero(refined.candidates[i].mask != coarse.candidates[i].mask), 0)
        << "candidate " << i;
  }
  // A few thousand of the frame's 307,200 pixels change side; the pile stays the pile.
  EXPECT_GT(std::abs(refined.foreground_fraction - coarse.foreground_fraction), 1e-3);
  EXPECT_LT(std::abs(refined.foreground_fraction - coarse.foreground_fraction), 0.05);

  // PipelineSettings::refine_masks off: no refiner, so the coarse foreground.
  PipelineSettings off;
  off.refine_masks = false;
  Pipeline without(DefaultModel(), off);
  EXPECT_EQ(without.Detect(Scene(), options).foreground_fraction, coarse.foreground_fraction);
}

TEST(PipelineModel, TheRerankingReordersTheCandidatesAndChangesNoMask) {
  // The shipped manifest re-ranks its grasps (rerank); PipelineSettings::rerank_grasps off
  // (graspd.yaml's model.rerank_grasps) gives the grasp head's order and scores.
  ASSERT_TRUE(LoadManifest(DefaultModel() / "manifest.json").rerank)
      << "the shipped weights re-rank their grasps";
  PipelineSettings off;
  off.rerank_grasps = false;
  Pipeline head_order(DefaultModel(), off);
  const DetectOptions options = EveryCandidateWithItsMask();
  const DetectionResult ranked = SharedPipeline().Detect(Scene(), options);
  const DetectionResult plain = head_order.Detect(Scene(), options);
  ASSERT_GE(ranked.candidates.size(), 5u);
  int moved = 0;
  int shared = 0;
  for (std::size_t i = 0; i < ranked.candidates.size(); ++i) {
    const Candidate& c = ranked.candidates[i];
    if (i > 0) {
      EXPECT_GE(ranked.candidates[i - 1].score, c.score) << "not in score order at " << i;
    }
    for (std::size_t k = 0; k < plain.candidates.size(); ++k) {
      const Candidate& p = plain.candidates[k];
      if (p.rect.x != c.rect.x || p.rect.y != c.rect.y || p.angle_bin != c.angle_bin) continue;
      ++shared;
      if (k != i) ++moved;
      EXPECT_NE(p.score, c.score) << "candidate " << i << " kept the head's score";
      EXPECT_EQ(cv::countNonZero(p.mask != c.mask), 0) << "candidate " << i << "'s mask changed";
    }
  }
  EXPECT_GE(shared, static_cast<int>(ranked.candidates.size()) / 2);
  EXPECT_GT(moved, 0) << "the re-ranking moved no candidate";
  for (const Candidate& p : plain.candidates) {
    EXPECT_GT(p.score, 0.0f);  // the head's: probabilities
    EXPECT_LE(p.score, 1.0f);
  }
}

TEST(PipelineModel, MasksSideBySideGiveTheSameCandidatesAsOneAtATime) {
  // threads 3: three masks at a time on three copies of the per-mask graph; threads 1: one.
  // With the checks on, Detect stops after max_candidates have passed: a batch's later masks
  // are computed and dropped, so the lists must still agree candidate for candidate.
  PipelineSettings one_setting;
  one_setting.threads = 1;
  PipelineSettings three_setting;
  three_setting.threads = 3;
  Pipeline one(DefaultModel(), one_setting);
  Pipeline three(DefaultModel(), three_setting);  // OpenCV's threads are now 3, for both
  for (const int max_candidates : {1, 2, 100}) {
    DetectOptions options;
    options.max_candidates = max_candidates;
    options.return_masks = true;
    const DetectionResult a = one.Detect(Scene(), options);
    const DetectionResult b = three.Detect(Scene(), options);
    ASSERT_EQ(a.candidates.size(), b.candidates.size()) << "max_candidates " << max_candidates;
    ASSERT_FALSE(a.candidates.empty());
    for (std::size_t i = 0; i < a.candidates.size(); ++i) {
      const Candidate& x = a.candidates[i];
      const Candidate& y = b.candidates[i];
      EXPECT_EQ(x.score, y.score) << i;
      EXPECT_EQ(x.passed, y.passed) << i;
      EXPECT_EQ(x.rejection, y.rejection) << i;
      EXPECT_EQ(x.p_WG, y.p_WG) << i;
      EXPECT_EQ(cv::countNonZero(x.mask != y.mask), 0) << "candidate " << i;
    }
  }
  cv::setNumThreads(-1);  // OpenCV's default again for the tests after this one
}

TEST(PipelineModel, OurConvolutionGivesOpenCVsCandidates) {
  PipelineSettings opencv_setting;
  opencv_setting.convolution = Convolution::kOpenCV;
  PipelineSettings fast_setting;
  fast_setting.convolution = Convolution::kFast;
  if (!FastConvolutionAvailable()) {
    try {
      Pipeline refused(DefaultModel(), fast_setting);
      ADD_FAILURE() << "convolution kFast was accepted on a CPU without AVX-512F";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("AVX-512F"), std::string::npos) << e.what();
    }
    GTEST_SKIP() << "this CPU lacks AVX-512F: our convolution cannot run";
  }
  Pipeline opencv(DefaultModel(), opencv_setting);
  Pipeline fast(DefaultModel(), fast_setting);
  EXPECT_FALSE(opencv.fast_convolution());
  EXPECT_TRUE(fast.fast_convolution());
  DetectOptions options;
  options.max_candidates = 100;
  options.return_masks = true;
  const DetectionResult a = opencv.Detect(Scene(), options);
  const DetectionResult b = fast.Detect(Scene(), options);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  ASSERT_FALSE(a.candidates.empty());
  for (std::size_t i = 0; i < a.candidates.size(); ++i) {
    const Candidate& x = a.candidates[i];
    const Candidate& y = b.candidates[i];
    EXPECT_NEAR(x.score, y.score, 1e-4) << i;
    EXPECT_NEAR(x.rect.x, y.rect.x, 1e-2) << i;
    EXPECT_NEAR(x.rect.y, y.rect.y, 1e-2) << i;
    EXPECT_EQ(x.angle_bin, y.angle_bin) << i;
    EXPECT_EQ(x.passed, y.passed) << i;
    // Sums in another order: a mask pixel whose logit is within rounding of the threshold may
    // flip, no more.
    EXPECT_LE(cv::countNonZero(x.mask != y.mask), 2) << "candidate " << i;
  }
}

TEST(PipelineModel, RefusesSettingsOutOfRange) {
  PipelineSettings s;
  s.max_blocked_fraction = 1.5;
  EXPECT_THROW(Pipeline(DefaultModel(), s), std::invalid_argument);
  s = {};
  s.safety_margin_m = -0.01;
  EXPECT_THROW(Pipeline(DefaultModel(), s), std::invalid_argument);
  s = {};
  s.trace_tolerance_m = std::nan("");
  try {
    Pipeline pipeline(DefaultModel(), s);
    ADD_FAILURE() << "a NaN trace tolerance was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("trace_tolerance_m"), std::string::npos) << e.what();
  }
  s = {};
  s.max_covered_fraction = 2.0;
  EXPECT_THROW(Pipeline(DefaultModel(), s), std::invalid_argument);
  s = {};
  s.max_centroid_moment_m3 = -1e-3;
  EXPECT_THROW(Pipeline(DefaultModel(), s), std::invalid_argument);
  s = {};
  s.max_load_moment_nm = -1.0;
  EXPECT_THROW(Pipeline(DefaultModel(), s), std::invalid_argument);
  s = {};
  s.wood_density_kg_m3 = 0.0;  // no weight: every moment would pass
  try {
    Pipeline pipeline(DefaultModel(), s);
    ADD_FAILURE() << "a wood density of 0 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("wood_density_kg_m3"), std::string::npos) << e.what();
  }
}

std::string FrameErrorOf(const std::function<void(RgbdFrame&)>& edit) {
  RgbdFrame frame = Scene();
  frame.bgr = frame.bgr.clone();
  frame.depth = frame.depth.clone();
  edit(frame);
  try {
    SharedPipeline().Detect(frame, {});
  } catch (const FrameError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(PipelineFrames, BadFramesGetErrorsNamingTheProblem) {
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.bgr.release(); }), "frame has no colour image");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.depth.release(); }), "frame has no depth image");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.bgr = cv::Mat(360, 480, CV_8UC1, cv::Scalar(0)); }),
            "colour image must be CV_8UC3 (BGR8), got CV_8UC1");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.depth.convertTo(f.depth, CV_16U, 1000.0); }),
            "depth image must be CV_32FC1 (metres), got CV_16UC1");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.depth = f.depth(cv::Rect(0, 0, 320, 240)).clone(); }),
            "depth size 320x240 differs from colour size 480x360");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.intrinsics.width = 640; }),
            "intrinsics are for 640x360, the images are 480x360");
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.intrinsics.fx = 0.0; }).rfind("intrinsics need", 0),
            0u);
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.X_WC.translation().x() = std::nan(""); }),
            "camera pose X_WC is not finite");
  const std::string no_depth = "depth image holds no valid value (all NaN, infinite or <= 0)";
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.depth.setTo(std::nanf("")); }), no_depth);
  EXPECT_EQ(FrameErrorOf([](RgbdFrame& f) { f.depth.setTo(0.0f); }), no_depth);
  EXPECT_EQ(
      FrameErrorOf([](RgbdFrame& f) { f.depth.setTo(std::numeric_limits<float>::infinity()); }),
      no_depth);
}

TEST(PipelineFrames, BadOptionsAreRefused) {
  DetectOptions o;
  o.max_candidates = 0;
  EXPECT_THROW(SharedPipeline().Detect(Scene(), o), std::invalid_argument);
  o = {};
  o.roi = cv::Rect(1000, 1000, 50, 50);
  try {
    SharedPipeline().Detect(Scene(), o);
    FAIL() << "accepted a region of interest outside the image";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(),
                 "region of interest [50 x 50 from (1000, 1000)] lies outside the 480x360 image");
  }
}

TEST(PipelineScene, CandidatesCarryChecksAnd3D) {
  DetectOptions options;
  options.max_candidates = 3;
  options.return_masks = true;
  const DetectionResult r = SharedPipeline().Detect(Scene(), options);
  ASSERT_FALSE(r.candidates.empty());
  int passed = 0;
  for (std::size_t i = 0; i < r.candidates.size(); ++i) {
    const Candidate& c = r.candidates[i];
    if (i > 0) {
      EXPECT_LE(c.score, r.candidates[i - 1].score);
    }
    EXPECT_EQ(c.passed, c.rejection.empty()) << c.rejection;
    EXPECT_EQ(c.mask.size(), Scene().bgr.size());
    EXPECT_GE(c.rect.theta, 0.0);
    EXPECT_LT(c.rect.theta, M_PI);
    // The bin's mean angle (the image is scaled evenly, so theta keeps its bin).
    EXPECT_NEAR(c.rect.theta, (c.angle_bin + 0.5) * M_PI / 18.0, 1e-6);
    if (!c.passed) continue;
    ++passed;
    EXPECT_TRUE(c.checks.single_piece);
    EXPECT_TRUE(c.checks.landing_zones_free);
    // The floor in view spans x 0.45..1.99 m, y −1.03..1.03 m; logs lie on it, at most a few
    // diameters high (docs/sim.md).
    EXPECT_GT(c.p_WG.x(), 0.4);
    EXPECT_LT(c.p_WG.x(), 2.0);
    EXPECT_LT(std::abs(c.p_WG.y()), 1.05);
    EXPECT_GT(c.p_WG.z(), 0.0);
    EXPECT_LT(c.p_WG.z(), 0.5);
    EXPECT_GT(c.diameter_m, 0.015);  // logs are 3..8 cm thick; masks are coarse
    EXPECT_LT(c.diameter_m, 0.16);
    EXPECT_GE(c.opening_m, c.diameter_m);
    EXPECT_LE(c.opening_m, PipelineSettings{}.grapple_max_opening_m);
    EXPECT_GE(c.yaw_W, 0.0);
    EXPECT_LT(c.yaw_W, M_PI);
    // The camera looks straight down with image right along W −y: yaw = theta − 90° (mod 180°).
    const double expected_yaw = std::fmod(c.rect.theta - M_PI / 2 + 2 * M_PI, M_PI);
    EXPECT_NEAR(std::remainder(c.yaw_W - expected_yaw, M_PI), 0.0, 1e-6);
  }
  EXPECT_LE(passed, options.max_candidates);
  EXPECT_GT(r.foreground_fraction, 0.0);
  std::printf("scene: candidates=%zu passed=%d\n", r.candidates.size(), passed);
  for (const Candidate& c : r.candidates) {
    std::printf(
        "  score=%.3f bin=%d passed=%d p_WG=(%.3f %.3f %.3f) yaw=%.1f deg d=%.3f m open=%.3f m "
        "%s\n",
        c.score, c.angle_bin, c.passed, c.p_WG.x(), c.p_WG.y(), c.p_WG.z(), c.yaw_W * 180 / M_PI,
        c.diameter_m, c.opening_m, c.rejection.c_str());
  }
}

TEST(PipelineScene, SameFrameSameResultAndMasksOnlyOnRequest) {
  DetectOptions options;
  options.max_candidates = 2;
  const DetectionResult a = SharedPipeline().Detect(Scene(), options);
  const DetectionResult b = SharedPipeline().Detect(Scene(), options);
  ASSERT_EQ(a.candidates.size(), b.candidates.size());
  for (std::size_t i = 0; i < a.candidates.size(); ++i) {
    EXPECT_EQ(a.candidates[i].score, b.candidates[i].score);
    EXPECT_EQ(a.candidates[i].rect.x, b.candidates[i].rect.x);
    EXPECT_EQ(a.candidates[i].p_WG, b.candidates[i].p_WG);
    EXPECT_TRUE(a.candidates[i].mask.empty());
  }
}

TEST(PipelineScene, RegionOfInterestKeepsCentresInside) {
  DetectOptions all;
  all.max_candidates = 100;
  all.sanity_checks = false;
  const DetectionResult everything = SharedPipeline().Detect(Scene(), all);
  ASSERT_GE(everything.candidates.size(), 2u);
  // A region around the best candidate's centre only.
  const Candidate& best = everything.candidates.front();
  DetectOptions some = all;
  some.roi =
      cv::Rect(static_cast<int>(best.rect.x) - 20, static_cast<int>(best.rect.y) - 20, 40, 40);
  const DetectionResult inside = SharedPipeline().Detect(Scene(), some);
  ASSERT_FALSE(inside.candidates.empty());
  EXPECT_LT(inside.candidates.size(), everything.candidates.size());
  EXPECT_EQ(inside.candidates.front().score, best.score);
  for (const Candidate& c : inside.candidates) {
    EXPECT_TRUE(
        some.roi.contains(cv::Point(static_cast<int>(c.rect.x), static_cast<int>(c.rect.y))));
  }
}

TEST(PipelineScene, PrintsStageTiming) {
  DetectOptions options;
  options.max_candidates = 5;
  const DetectionResult r = SharedPipeline().Detect(Scene(), options);
  const Timing& t = r.timing;
  std::printf(
      "timing %s (%dx%d, %zu candidates): preprocess=%.1f trunk=%.1f proposals=%.1f "
      "grasp_head=%.1f instance=%.1f checks=%.1f total=%.1f ms\n",
      Scene().frame_id.c_str(), Scene().bgr.cols, Scene().bgr.rows, r.candidates.size(),
      t.preprocess_ms, t.trunk_ms, t.proposals_ms, t.grasp_head_ms, t.instance_ms, t.checks_ms,
      t.total_ms);
  const double stages =
      t.preprocess_ms + t.trunk_ms + t.proposals_ms + t.grasp_head_ms + t.instance_ms + t.checks_ms;
  EXPECT_GT(t.trunk_ms, 0.0);
  EXPECT_LE(stages, t.total_ms + 1e-6);
}

}  // namespace
}  // namespace cranepick::detection
