// grade-bench: the detector and the sequencer's choice graded against the world's grasp rules,
// offline, in one process: no DDS, no PLC, no crane motion. What `crane-sim run` measures in
// minutes, in seconds, for tuning detection's sanity checks. Prints figures; never passes or fails
// on them.
//
//   grade-bench [--model DIR] [--piles N] [--seed S] [--min-logs A] [--max-logs B]
//               [--no-sanity-checks] [--attempt-limit K] [--csv FILE] [--overlays DIR]
//               [--threads T] [--graspd-config F] [--sequencer-config F] [--crane F] [--camera F]
//
// Per pile p (0-based) the world of run p of `crane-sim run --seed S --runs N --min-logs A
// --max-logs B`: the same pile seed (PileSeed) and size (PileSizes), the same scene (WorldScene)
// with the crane parked out of the camera's view. Then, until the pile ends:
//
// 1. The camera frame of the world now (sim::Renderer, sensor effects on, fresh noise per frame
//    as `crane-sim world` draws it), as the camera driver publishes it (ToRgbdFrame).
// 2. The detection pipeline configured as graspd is (its graspd.yaml, LoadGraspdConfig), the
//    request as the sequencer makes it (detect.max_candidates), graspd's verdict (VerdictOn:
//    NO_GRASP when no candidate passed the checks) and the reply as the sequencer reads it
//    (ToDetection). NO_GRASP ends the pile as it ends the sequencer's run (EndsWithNoGrasp: with
//    the checks, or without them when no candidate came at all).
// 3. The sequencer's choice: in its order (ChoiceOrder: with detect.prefer_untried_logs the
//    candidates on a log tried earlier in the pile last), the first candidate not skipped before
//    planning (SkipBeforePlanning: sanity checks, tries of the same grasp) whose pick-and-place
//    waypoints PlanPickAndPlace accepts. The IK planning of the motion is skipped: every such
//    candidate counts as reachable. Detections in a row without a choice end the pile after
//    detect.max_unusable_detections.
// 4. The chosen grasp as commanded (CommandedGrasp) made with perfect positioning
//    (World::PickIdeal): held, the log goes into the container and the logs on it resettle;
//    otherwise the world is unchanged and the next frame (fresh noise) may offer the same grasp.
//    Every candidate of every detection is judged the same way (World::JudgeIdeal) for --csv.
//
// Ends with per-reason counts of the chosen grasps, the sanity checks against the ideal outcome
// over every candidate, and
// grade-bench: piles=N attempts=A held=H success_rate=R logs_left=L
// grade-bench: seconds=T detections=D render_ms_mean=T detect_ms_mean=T

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/clock.h"
#include "common/format.h"
#include "detection/pipeline.h"
#include "kinematics/crane_model.h"
#include "kinematics/forward_kinematics.h"
#include "kinematics/waypoints.h"
#include "messaging/messages.h"
#include "sequencer/config.h"
#include "sequencer/dds_links.h"
#include "sequencer/sequencer.h"
#include "service/graspd_config.h"
#include "service/overlay.h"
#include "sim/cell/world_dds.h"
#include "sim/experiment/experiment_runner.h"
#include "sim/render/camera.h"
#include "sim/render/renderer.h"
#include "sim/world/random.h"
#include "sim/world/world.h"

namespace {

using namespace cranepick;
using Clock = std::chrono::steady_clock;

/// The grapple's opening when the world starts (WorldServerOptions::initial_opening).
constexpr double kInitialOpening = 0.10;

struct Options {
  std::string model_dir = "model/weights/default";
  std::string graspd_config = "deploy/config/graspd.yaml";
  std::string sequencer_config = "deploy/config/sequencer.yaml";
  std::string crane_config = "deploy/config/crane.yaml";
  std::string camera_config = "deploy/config/camera.yaml";
  sim::ExperimentOptions experiment;  // runs, seed, min_logs, max_logs as crane-sim run
  bool no_sanity_checks = false;
  int attempt_limit = 30;
  std::string csv;
  std::string overlays;  // folder for the picture of every failed chosen grasp and of the last
                         // detection of a pile that ends with logs left; empty = none
  int threads = 1;
};

using cranepick::Fixed;

/// A CSV field: quoted, inner quotes doubled.
std::string Quoted(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

/// The world's outcome of a grasp commanded like `commanded`, with perfect positioning.
struct Judged {
  std::string reason;  // GraspReasonName, or "invalid" when the world refused the grasp
  std::string detail;
  std::optional<sim::GraspReason> verdict;
  /// The log the jaws close on (none: NaN): its length, and how far along its axis the detected
  /// middle (p_W_centroid, which the sequencer centres over the container) lies from its real
  /// one, m. A released log misses the container's floor when this exceeds half of what the
  /// container is longer than the log.
  double log_length_m = std::numeric_limits<double>::quiet_NaN();
  double middle_error_m = std::numeric_limits<double>::quiet_NaN();
  int log_id = -1;  ///< the world's id of that log; -1: none
  /// Where the jaws clamp the log (held, pinned, slip): the load's moment about them on the lift
  /// in the world, N·m; NaN otherwise.
  double load_moment_nm = std::numeric_limits<double>::quiet_NaN();
};

sim::CommandedGrasp ToWorld(const kinematics::GraspInW& commanded, int attempt) {
  return sim::CommandedGrasp{static_cast<std::uint32_t>(attempt), commanded.p_WG, commanded.yaw,
                             commanded.opening};
}

Judged Judge(const sim::GraspOutcome& outcome) {
  return Judged{std::string(sim::GraspReasonName(outcome.reason)), outcome.detail, outcome.reason};
}

/// Counts of the ideal outcomes, by reason, in GraspReason order; "invalid" last.
class ReasonCounts {
 public:
  void Add(const Judged& judged) { ++counts_[judged.reason]; }
  int held() const { return Count(std::string(sim::GraspReasonName(sim::GraspReason::kHeld))); }
  int total() const {
    int sum = 0;
    for (const auto& [reason, count] : counts_) sum += count;
    return sum;
  }
  int Count(const std::string& reason) const {
    const auto it = counts_.find(reason);
    return it == counts_.end() ? 0 : it->second;
  }
  /// `name=count` for every reason that occurred, space-separated.
  std::string Line() const {
    std::string line;
    const auto add = [&](const std::string& name) {
      if (const int n = Count(name); n > 0)
        line += (line.empty() ? "" : " ") + name + "=" + std::to_string(n);
    };
    for (int k = 0; k < sim::kNumGraspReasons; ++k) {
      add(std::string(sim::GraspReasonName(static_cast<sim::GraspReason>(k))));
    }
    add("invalid");
    return line.empty() ? "-" : line;
  }

 private:
  std::map<std::string, int> counts_;
};

/// Everything the bench loads once.
struct Setup {
  kinematics::CraneModel model;
  sim::CameraModel camera;
  sequencer::SequencerConfig sequencer;
  service::GraspdConfig graspd;
};

Setup Load(const Options& options) {
  Setup setup;
  setup.model = kinematics::LoadCraneModel(options.crane_config);
  setup.camera = sim::LoadCameraModel(options.camera_config);
  setup.sequencer = sequencer::LoadSequencerConfig(options.sequencer_config, setup.model);
  if (options.no_sanity_checks) setup.sequencer.detect.sanity_checks = false;
  setup.graspd = service::LoadGraspdConfig(options.graspd_config);
  setup.graspd.model_dir = options.model_dir;
  setup.graspd.pipeline.threads = options.threads;
  return setup;
}

/// Totals over every pile.
struct Totals {
  int attempts = 0;
  int logs_left = 0;
  int detections = 0;
  double render_ms = 0.0;
  double detect_ms = 0.0;
  ReasonCounts chosen;             // the ideal outcome of each chosen grasp
  ReasonCounts passed_candidates;  // of every candidate that passed the checks
  ReasonCounts rejected_candidates;
  std::map<std::string, int> ends;
  /// Chosen grasps that hold their log whose detected middle lies farther from the log's real
  /// one than the container leaves to spare: released centred on it, the log lands on a rim.
  int release_off = 0;
};

class Grader final {
 public:
  Grader(const Options& options, const Setup& setup, std::ofstream* csv)
      : options_(options),
        setup_(setup),
        pipeline_(setup.graspd.model_dir, setup.graspd.pipeline),
        renderer_(setup.camera),
        container_(sim::ContainerInCell(setup.sequencer.cell)),
        p_WG_park_(kinematics::ComputeGrapplePose(setup.model, setup.sequencer.park).p_WG),
        csv_(csv) {}

  const std::string& model_id() const { return pipeline_.model_id(); }

  /// Picks pile `pile` (its seed and size) to its end; returns the progress line.
  std::string Grade(int pile, std::uint64_t seed, int logs, Totals& totals) {
    const auto start = Clock::now();
    sim::Scene scene = sim::WorldScene(container_, logs, seed);
    const std::uint64_t scene_seed = scene.seed;
    const int logs_in_pile = static_cast<int>(scene.logs.size());
    sim::World world(setup_.model, std::move(scene));
    const kinematics::GrappleGeometry& grapple = setup_.model.grapple;
    world.Update(0.0, setup_.sequencer.park,
                 std::clamp(kInitialOpening, grapple.min_opening, grapple.max_opening));

    const sequencer::SequencerConfig& config = setup_.sequencer;
    std::vector<sequencer::DetectedGrasp> tried;
    int attempts = 0;
    int held = 0;
    int unusable = 0;
    std::string end;
    for (std::uint64_t frame_index = 0;; ++frame_index) {
      if (attempts >= options_.attempt_limit) {
        end = "attempt_limit";
        break;
      }
      const sequencer::Detection detection = Detect(world, scene_seed, frame_index, totals);
      std::vector<Judged> judged;
      std::vector<kinematics::GraspInW> commanded;
      for (const sequencer::DetectedGrasp& candidate : detection.candidates) {
        commanded.push_back(sequencer::CommandedGrasp(setup_.model, config.grip, candidate));
        try {
          const sim::GraspOutcome outcome =
              world.JudgeIdeal(ToWorld(commanded.back(), attempts + 1));
          judged.push_back(Judge(outcome));
          if (outcome.log_id >= 1) {  // ids are 1…N, in the order of World::logs()
            const sim::Log& log = world.logs()[static_cast<std::size_t>(outcome.log_id - 1)];
            judged.back().log_id = outcome.log_id;
            if (outcome.clamps()) judged.back().load_moment_nm = outcome.load_moment;
            judged.back().log_length_m = log.length;
            judged.back().middle_error_m =
                std::abs((candidate.grasp.p_W_centroid - log.p_W()).dot(log.axis_W()));
          }
        } catch (const std::invalid_argument& e) {
          judged.push_back(Judged{"invalid", e.what(), std::nullopt});
        }
        (candidate.passed ? totals.passed_candidates : totals.rejected_candidates)
            .Add(judged.back());
      }

      int chosen = -1;
      std::vector<std::string> skipped(detection.candidates.size());
      if (detection.status == sequencer::DetectionStatus::kOk) {
        for (const int k : sequencer::ChoiceOrder(tried, detection.candidates, config.detect)) {
          const auto i = static_cast<std::size_t>(k);
          skipped[i] = sequencer::SkipBeforePlanning(tried, detection.candidates[i], config.detect);
          if (!skipped[i].empty()) continue;
          try {
            kinematics::PlanPickAndPlace(setup_.model, config.cell, commanded[i], p_WG_park_);
            chosen = k;
            break;
          } catch (const std::invalid_argument& e) {
            skipped[i] = e.what();
          }
        }
      }
      WriteRows(pile, attempts + 1, static_cast<int>(frame_index) + 1, detection, commanded, judged,
                skipped, chosen);

      if (sequencer::EndsWithNoGrasp(detection, config.detect)) {
        end = "no_grasp";
        break;
      }
      if (chosen < 0) {
        if (++unusable >= config.detect.max_unusable_detections) {
          end = "no_usable_candidate";
          break;
        }
        continue;
      }
      unusable = 0;
      ++attempts;
      tried.push_back(detection.candidates[chosen]);
      const Judged& outcome = judged[chosen];
      totals.chosen.Add(outcome);
      const bool release_off = outcome.reason == "held" &&
                               outcome.middle_error_m > 0.5 * container_.length - container_.wall -
                                                            0.5 * outcome.log_length_m;
      if (release_off) ++totals.release_off;
      if (!options_.overlays.empty() && (outcome.reason != "held" || release_off)) {
        WriteOverlay(pile, attempts, chosen, release_off ? "-release-off" : "");
      }
      if (outcome.verdict) {
        const sim::GraspOutcome picked = world.PickIdeal(ToWorld(commanded[chosen], attempts));
        held += picked.held() ? 1 : 0;
      }
    }
    if (!options_.overlays.empty() && world.logs_left() > 0) {
      WriteOverlay(pile, attempts, -1, "-end-" + end);
    }
    totals.attempts += attempts;
    totals.logs_left += world.logs_left();
    ++totals.ends[end];
    return "pile " + std::to_string(pile + 1) + "/" + std::to_string(options_.experiment.runs) +
           ": seed " + std::to_string(seed) + ", " + std::to_string(logs_in_pile) +
           " logs: attempts=" + std::to_string(attempts) + " held=" + std::to_string(held) +
           " logs_left=" + std::to_string(world.logs_left()) + " end=" + end + " in " +
           Fixed(MsSince(start) / 1000.0, 1) + " s";
  }

 private:
  /// The last detection's picture with the chosen candidate first (drawn as the selected one);
  /// `chosen` < 0: in the detection's own order (which may hold no candidate at all).
  void WriteOverlay(int pile, int attempt, int chosen, const std::string& suffix) {
    messaging::DetectReply reply = last_reply_;
    if (chosen > 0) {
      std::rotate(reply.candidates.begin(), reply.candidates.begin() + chosen,
                  reply.candidates.begin() + chosen + 1);
    }
    const std::string file = options_.overlays + "/pile-" + std::to_string(pile + 1) + "-attempt-" +
                             std::to_string(attempt) + suffix + ".png";
    if (!cv::imwrite(file, service::DrawDetections(last_bgr_, reply))) {
      throw std::runtime_error(file + ": cannot write the overlay");
    }
  }

  /// The camera frame of the world now, detected on as graspd does and read as the sequencer
  /// reads graspd's reply.
  sequencer::Detection Detect(const sim::World& world, std::uint64_t scene_seed,
                              std::uint64_t frame_index, Totals& totals) {
    auto start = Clock::now();
    sim::Scene now = world.SceneNow();
    now.seed = sim::MixSeed(scene_seed, frame_index);  // fresh sensor noise every frame
    sim::WorldFrame frame;
    frame.wall = std::chrono::system_clock::now();
    frame.index = frame_index;
    sim::RenderOptions render_options;
    render_options.sensor_effects = true;
    frame.frame = renderer_.Render(now, render_options);
    const detection::RgbdFrame rgbd = sim::ToRgbdFrame(frame, setup_.camera);
    totals.render_ms += MsSince(start);

    start = Clock::now();
    detection::DetectOptions detect_options;
    detect_options.max_candidates = setup_.sequencer.detect.max_candidates;
    messaging::DetectReply reply;
    reply.model_id = pipeline_.model_id();
    reply.frame_stamp_s = rgbd.stamp_s;
    reply.frame_id = rgbd.frame_id;
    detect_options.return_masks = !options_.overlays.empty();
    reply.candidates = pipeline_.Detect(rgbd, detect_options).candidates;
    last_checks_.clear();
    for (const detection::Candidate& c : reply.candidates) last_checks_.push_back(c.checks);
    messaging::ReplyVerdict verdict = messaging::VerdictOn(reply.candidates);
    reply.status = verdict.status;
    reply.message = std::move(verdict.message);
    totals.detect_ms += MsSince(start);
    ++totals.detections;
    sequencer::Detection detection = sequencer::ToDetection(reply);
    if (!options_.overlays.empty()) {
      last_bgr_ = rgbd.bgr;
      last_reply_ = std::move(reply);
    }
    return detection;
  }

  void WriteRows(int pile, int attempt, int detection_number, const sequencer::Detection& detection,
                 const std::vector<kinematics::GraspInW>& commanded,
                 const std::vector<Judged>& judged, const std::vector<std::string>& skipped,
                 int chosen) {
    if (csv_ == nullptr) return;
    for (std::size_t i = 0; i < detection.candidates.size(); ++i) {
      const sequencer::DetectedGrasp& c = detection.candidates[i];
      const double centroid_offset = (c.grasp.p_WG - c.grasp.p_W_centroid).head<2>().norm();
      *csv_ << pile << ',' << attempt << ',' << detection_number << ',' << i << ','
            << Fixed(c.score, 4) << ',' << (c.passed ? 1 : 0) << ',' << Quoted(c.rejection) << ','
            << (static_cast<int>(i) == chosen ? 1 : 0) << ',' << Fixed(centroid_offset, 4) << ','
            << Fixed(c.diameter, 4) << ',' << Fixed(c.grasp.opening, 4) << ','
            << Fixed(commanded[i].p_WG.z(), 4) << ',' << judged[i].reason << ','
            << Quoted(judged[i].detail) << ',' << Quoted(skipped[i]);
      // The sanity checks' figures, where this detection ran them in process (empty otherwise).
      const detection::SanityChecks* k = i < last_checks_.size() ? &last_checks_[i] : nullptr;
      using Checks = detection::SanityChecks;
      const auto check = [k](double Checks::*field, int digits) {
        return k != nullptr ? Fixed(k->*field, digits) : std::string();
      };
      const auto figure = [](double v) { return std::isnan(v) ? std::string() : Fixed(v, 4); };
      *csv_ << ',' << check(&Checks::covered_fraction, 4) << ','
            << check(&Checks::traced_length_px, 1) << ',' << check(&Checks::axis_angle_deg, 1)
            << ',' << figure(judged[i].log_length_m) << ',' << figure(judged[i].middle_error_m)
            << ',' << check(&Checks::traced_length_m, 4) << ','
            << check(&Checks::traced_beyond_mask_m, 4) << ','
            << (k != nullptr ? (k->traced_under_higher ? "1" : "0") : "") << ','
            << (judged[i].log_id >= 1 ? std::to_string(judged[i].log_id) : "") << ','
            << figure(judged[i].load_moment_nm) << ',' << check(&Checks::own_moment_nm, 3) << ','
            << check(&Checks::load_moment_nm, 3) << '\n';
    }
  }

  const Options& options_;
  const Setup& setup_;
  detection::Pipeline pipeline_;
  std::vector<detection::SanityChecks> last_checks_;  // the last detection's, for --csv
  cv::Mat last_bgr_;  // --overlays: the last detection's frame and reply
  messaging::DetectReply last_reply_;
  const sim::Renderer renderer_;
  const sim::Container container_;
  const Eigen::Vector3d p_WG_park_;
  std::ofstream* csv_;
};

std::string FractionLine(const ReasonCounts& counts) {
  const int total = counts.total();
  return std::to_string(total) + " (held " + std::to_string(counts.held()) + ", " +
         Fixed(total > 0 ? static_cast<double>(counts.held()) / total : 0.0, 4) +
         "): " + counts.Line();
}

int Run(const Options& options) {
  const auto start = Clock::now();
  const Setup setup = Load(options);
  std::optional<std::ofstream> csv;
  if (!options.csv.empty()) {
    csv.emplace(options.csv);
    if (!*csv) throw std::runtime_error(options.csv + ": cannot write");
    *csv << "pile,attempt,detection,candidate,score,passed,rejection,chosen,centroid_offset_m,"
            "diameter_m,opening_m,commanded_z_m,ideal_reason,ideal_detail,skipped,covered_fraction,"
            "traced_length_px,axis_angle_deg,log_length_m,middle_error_m,traced_length_m,"
            "traced_beyond_mask_m,traced_under_higher,log_id,world_moment_nm,own_moment_nm,"
            "load_moment_nm\n";
  }
  Grader grader(options, setup, csv ? &*csv : nullptr);
  const std::vector<int> sizes = sim::PileSizes(options.experiment);
  std::string size_list;
  for (const int n : sizes) size_list += (size_list.empty() ? "" : ",") + std::to_string(n);
  std::fprintf(stderr,
               "grade-bench: model %s, sanity checks %s, seed %llu, %d piles of %s logs; IK "
               "planning skipped (every candidate counts as reachable)\n",
               grader.model_id().c_str(), setup.sequencer.detect.sanity_checks ? "on" : "off",
               static_cast<unsigned long long>(options.experiment.seed), options.experiment.runs,
               size_list.c_str());

  Totals totals;
  for (int p = 0; p < options.experiment.runs; ++p) {
    const std::string line = grader.Grade(p, sim::PileSeed(options.experiment.seed, p),
                                          sizes[static_cast<std::size_t>(p)], totals);
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  if (csv) csv->flush();

  std::string ends;
  for (const auto& [reason, count] : totals.ends) {
    ends += (ends.empty() ? "" : " ") + reason + "=" + std::to_string(count);
  }
  const int held = totals.chosen.held();
  const double rate = totals.attempts > 0 ? static_cast<double>(held) / totals.attempts : 0.0;
  const int detections = std::max(totals.detections, 1);
  std::printf("grade-bench: ideal outcome of the chosen grasps: %s\n",
              totals.chosen.Line().c_str());
  std::printf("grade-bench: candidates that passed the checks: %s\n",
              FractionLine(totals.passed_candidates).c_str());
  std::printf("grade-bench: candidates that failed the checks: %s\n",
              FractionLine(totals.rejected_candidates).c_str());
  std::printf("grade-bench: pile ends: %s\n", ends.c_str());
  std::printf(
      "grade-bench: held grasps whose detected log middle is off by more than the container's "
      "spare length: release_off=%d\n",
      totals.release_off);
  std::printf("grade-bench: piles=%d attempts=%d held=%d success_rate=%.4f logs_left=%d\n",
              options.experiment.runs, totals.attempts, held, rate, totals.logs_left);
  std::printf("grade-bench: seconds=%.1f detections=%d render_ms_mean=%.1f detect_ms_mean=%.1f\n",
              MsSince(start) / 1000.0, totals.detections, totals.render_ms / detections,
              totals.detect_ms / detections);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"grade-bench: detection and the sequencer's choice graded by the world's rules"};
  Options options;
  app.add_option("--model", options.model_dir, "model directory (overrides graspd's model.dir)")
      ->capture_default_str();
  app.add_option("--graspd-config", options.graspd_config, "graspd.yaml")->capture_default_str();
  app.add_option("--sequencer-config", options.sequencer_config, "sequencer.yaml")
      ->capture_default_str();
  app.add_option("--crane", options.crane_config, "crane.yaml")->capture_default_str();
  app.add_option("--camera", options.camera_config, "camera.yaml")->capture_default_str();
  app.add_option("--piles", options.experiment.runs, "piles to pick (crane-sim run --runs)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--seed", options.experiment.seed, "experiment seed (as crane-sim run --seed)")
      ->capture_default_str();
  app.add_option("--min-logs", options.experiment.min_logs,
                 "logs per pile, at least (0: max-logs - 3)")
      ->check(CLI::Range(0, 60))
      ->capture_default_str();
  app.add_option("--max-logs", options.experiment.max_logs, "logs per pile, at most")
      ->check(CLI::Range(1, 60))
      ->capture_default_str();
  app.add_flag("--no-sanity-checks", options.no_sanity_checks,
               "choose candidates whatever detection's sanity checks said");
  app.add_option("--attempt-limit", options.attempt_limit, "picks per pile, at most")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--csv", options.csv, "one row per candidate of every detection");
  app.add_option("--overlays", options.overlays,
                 "existing folder: the picture of every chosen grasp that failed, and of the "
                 "last detection of every pile that ends with logs left");
  app.add_option("--threads", options.threads, "OpenCV threads, 0 = OpenCV's default")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (options.experiment.min_logs > options.experiment.max_logs) {
    std::fprintf(stderr, "grade-bench: --min-logs (%d) must not exceed --max-logs (%d)\n",
                 options.experiment.min_logs, options.experiment.max_logs);
    return 2;
  }
  try {
    return Run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grade-bench: %s\n", e.what());
    return 1;
  }
}
