// crane-sim: the synthetic world. Subcommands:
//   dataset  random log piles rendered and labelled, written in the OCID_grasp layout
//   render   one scene with pictures of its ground truth, for a person to look at
//   world    the simulated cell behind the crane PC's cables: the emulated PLC on Modbus/TCP
//            driving the simulated crane, the pile, the container and the ceiling camera on DDS
//   run      the closed-loop experiment: world, graspd and crane-sequencer as separate processes,
//            N piles picked to the end, the paper's Table 3 and a report folder

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <exception>
#include <filesystem>
#include <mutex>
#include <string>

#include <CLI/CLI.hpp>
#include <malloc.h>
#include <opencv2/core.hpp>
#include <unistd.h>

#include "common/config.h"
#include "common/install_paths.h"
#include "common/signals.h"
#include "kinematics/waypoints.h"
#include "sim/cell/world_dds.h"
#include "sim/cell/world_server.h"
#include "sim/datasets/dataset_writer.h"
#include "sim/datasets/files.h"
#include "sim/datasets/ocid_grasp.h"
#include "sim/datasets/scene_json.h"
#include "sim/experiment/experiment.h"
#include "sim/experiment/experiment_runner.h"
#include "sim/render/camera.h"
#include "sim/render/visualise.h"
#include "sim/world/world.h"

namespace {

using namespace cranepick::sim;  // NOLINT(google-build-using-namespace)

/// Options every subcommand shares: where the camera and the cell come from, and the resolution.
struct WorldOptions {
  std::string camera_file = cranepick::DefaultConfig("camera.yaml");
  std::string sequencer_file = cranepick::DefaultConfig("sequencer.yaml");
  int width = 0;
  int height = 0;
  int min_logs = 1;
  int max_logs = 12;

  void AddTo(CLI::App& command) {
    command.add_option("--camera", camera_file, "camera YAML (intrinsics, X_WC, sensor)")
        ->check(CLI::ExistingFile)
        ->capture_default_str();
    command.add_option("--sequencer", sequencer_file, "sequencer YAML (the container's place)")
        ->check(CLI::ExistingFile)
        ->capture_default_str();
    command.add_option("--width", width, "image width in px (intrinsics scale with it)")
        ->check(CLI::Range(16, 8192));
    command.add_option("--height", height, "image height in px")->check(CLI::Range(16, 8192));
    command.add_option("--min-logs", min_logs, "fewest logs in a pile")
        ->check(CLI::Range(1, 255))
        ->capture_default_str();
    command.add_option("--max-logs", max_logs, "most logs in a pile")
        ->check(CLI::Range(1, 255))
        ->capture_default_str();
  }

  /// Throws std::invalid_argument for option combinations CLI11 cannot check alone.
  void Check() const {
    if ((width == 0) != (height == 0)) {
      throw std::invalid_argument("--width and --height go together (give both or neither)");
    }
    if (min_logs > max_logs) {
      throw std::invalid_argument("--min-logs (" + std::to_string(min_logs) +
                                  ") must not exceed --max-logs (" + std::to_string(max_logs) +
                                  ")");
    }
  }

  CameraModel Camera() const {
    CameraModel camera = LoadCameraModel(camera_file);
    if (width > 0) camera.intrinsics = camera.intrinsics.Resized(width, height);
    return camera;
  }

  Container ContainerInCell() const {
    const auto sequencer = cranepick::ConfigNode::LoadFile(sequencer_file);
    return cranepick::sim::ContainerInCell(
        cranepick::kinematics::ParseCellLayout(sequencer.Child("cell")));
  }

  PileSpec Pile() const {
    PileSpec pile;
    pile.min_logs = min_logs;
    pile.max_logs = max_logs;
    return pile;
  }
};

/// Progress on stderr: a bar on a terminal; elsewhere (CI logs, journald, nohup files, which keep
/// every carriage return) a plain line every 30 s. The summary line on stdout ends either.
class ProgressBar {
 public:
  ProgressBar() : terminal_(isatty(STDERR_FILENO) == 1), start_(Clock::now()), last_(start_) {}

  void Show(int done, int total) {
    const auto now = Clock::now();
    const double seconds = std::chrono::duration<double>(now - start_).count();
    const double rate = seconds > 0.0 ? done / seconds : 0.0;
    if (!terminal_) {
      if (now - last_ < std::chrono::seconds(30)) return;
      last_ = now;
      std::fprintf(stderr, "dataset: %d/%d scenes, %.1f scenes/s, %.0f s\n", done, total, rate,
                   seconds);
      std::fflush(stderr);
      return;
    }
    constexpr int kWidth = 30;
    const int filled = total > 0 ? done * kWidth / total : kWidth;
    std::fprintf(stderr, "\rdataset: [%s%s] %d/%d scenes, %.1f scenes/s",
                 std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(), done,
                 total, rate);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  bool terminal_;
  Clock::time_point start_;
  Clock::time_point last_;
};

int RunDataset(const WorldOptions& world, const std::string& out, int scenes, std::uint64_t seed,
               int threads) {
  world.Check();
  DatasetOptions options;
  options.out = out;
  options.scenes = scenes;
  options.seed = seed;
  options.pile = world.Pile();
  options.threads = threads;
  cv::setNumThreads(0);  // the dataset's own threads use the cores
  // Every frame allocates and frees megabytes of images; keep them in the heap instead of mapping
  // and unmapping them each time (page faults cost a fifth of a frame on this machine).
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  ProgressBar bar;
  const DatasetStats stats = WriteDataset(world.Camera(), world.ContainerInCell(), options,
                                          [&bar](int done, int total) { bar.Show(done, total); });
  std::printf("dataset: scenes=%d logs=%ld grasps=%ld seconds=%.2f scenes_per_s=%.1f\n",
              stats.scenes, stats.logs, stats.grasps, stats.seconds,
              stats.seconds > 0.0 ? stats.scenes / stats.seconds : 0.0);
  return 0;
}

int RunRender(const WorldOptions& world, const std::string& out, std::uint64_t seed, bool ideal) {
  world.Check();
  const CameraModel camera = world.Camera();
  const Renderer renderer(camera);
  RenderOptions render_options;
  render_options.sensor_effects = !ideal;
  const RenderedScene scene = MakeScene(renderer, world.ContainerInCell(), world.Pile(), {}, seed,
                                        "seed_" + std::to_string(seed), render_options);
  const std::filesystem::path dir(out);
  std::filesystem::create_directories(dir);
  std::vector<cranepick::camera::GraspRectangle> rectangles;
  for (const LabelledGrasp& grasp : scene.grasps) rectangles.push_back(grasp.rectangle);
  namespace ds = cranepick::datasets;
  ds::WritePngAtomically(dir / "rgb.png", scene.frame.bgr);
  if (!scene.frame.bgr_right.empty()) {
    ds::WritePngAtomically(dir / "rgb_right.png", scene.frame.bgr_right);
  }
  ds::WritePngAtomically(dir / "depth.png", ds::DepthToMillimetres(scene.frame.depth));
  ds::WritePngAtomically(dir / "depth_exact.png", ds::DepthToMillimetres(scene.frame.depth_exact));
  cv::Mat mask;
  scene.frame.instances.convertTo(mask, CV_8U);
  ds::WritePngAtomically(dir / "instances.png", mask);
  ds::WriteFileAtomically(dir / "grasps.txt", ds::FormatCornerFile(rectangles));
  ds::WriteFileAtomically(
      dir / "scene.json",
      SceneRecordText(SceneRecord(scene.name, scene.scene, camera, scene.frame, scene.grasps)));
  ds::WritePngAtomically(dir / "ground_truth.png",
                         DrawGroundTruth(scene.frame.bgr, scene.frame.instances, rectangles));
  const double camera_height = camera.X_WC.translation().z();
  ds::WritePngAtomically(dir / "depth_colour.png",
                         FalseColourDepth(scene.frame.depth, camera_height - 0.5, camera_height));
  ds::WritePngAtomically(
      dir / "depth_exact_colour.png",
      FalseColourDepth(scene.frame.depth_exact, camera_height - 0.5, camera_height));
  std::printf("render: seed=%llu logs=%zu grasps=%zu out=%s\n",
              static_cast<unsigned long long>(seed), scene.scene.logs.size(), scene.grasps.size(),
              dir.string().c_str());
  return 0;
}

/// `crane-sim world`: serves until SIGINT or SIGTERM.
int RunWorld(const WorldServerOptions& options, int domain, const std::string& dds_security) {
  // The signals are taken by this thread alone (sigtimedwait below): block them before any
  // thread (PLC, Modbus, DDS, camera) starts, so that every thread inherits the mask.
  const sigset_t signals = cranepick::BlockTerminationSignals();

  const std::optional<cranepick::dds::ParticipantSecurity> security =
      dds_security.empty()
          ? std::nullopt
          : std::optional(cranepick::dds::ParticipantSecurity::FromFolder(dds_security));
  WorldServer world(options);
  WorldDds dds(domain, world.camera(), security ? &*security : nullptr);
  std::mutex out;
  const auto print = [&out](const std::string& line) {
    const std::lock_guard lock(out);
    std::printf("crane-sim world: %s\n", line.c_str());
    std::fflush(stdout);
  };
  dds.StartPickEvents([&world](const CommandedGrasp& grasp) { world.SetCommandedGrasp(grasp); });
  world.Start(
      [&](const WorldEvent& event) {
        print(FormatWorldEvent(event));
        try {
          dds.PublishEvent(event);
        } catch (const std::exception& e) {
          print(std::string("event not published: ") + e.what());
        }
      },
      [&](const WorldFrame& frame) {
        try {
          dds.PublishFrame(frame);
        } catch (const std::exception& e) {
          print(std::string("frame not published: ") + e.what());
        }
      });
  if (security) print(security->Describe());
  print("ready port=" + std::to_string(world.port()) + " domain=" + std::to_string(domain) +
        " logs=" + std::to_string(world.logs()));
  // The watchdog: a camera that publishes nothing, or a world that stops ticking, for
  // 5 s of real time (or five of its periods, when those are longer) says so once on stdout (an
  // error line), and again when it recovers.
  using Seconds = std::chrono::duration<double>;
  struct Progress {
    const char* what;
    Seconds stalled;
    std::uint64_t count = 0;
    std::chrono::steady_clock::time_point since = std::chrono::steady_clock::now();
    bool reported = false;
  };
  const double frame_period = options.frame_rate > 0.0 ? 1.0 / options.frame_rate : 0.0;
  Progress camera{"camera", Seconds(std::max(5.0, 5.0 * frame_period / options.speed))};
  Progress tick{"world tick", Seconds(std::max(5.0, 5.0 * options.tick / options.speed))};
  const auto watch = [&](Progress& p, std::uint64_t count, const char* unit) {
    const auto now = std::chrono::steady_clock::now();
    if (count != p.count) {
      if (p.reported) {
        print(std::string(p.what) + " resumed: " + std::to_string(count) + " " + unit);
      }
      p = Progress{p.what, p.stalled, count, now, false};
      return;
    }
    if (p.reported || now - p.since < p.stalled) return;
    p.reported = true;
    char line[240];
    std::snprintf(line, sizeof line,
                  "error: %s stalled: no new %s for %.1f s (%llu so far, simulated t=%.3f, "
                  "%llu frames, %llu world updates)",
                  p.what, unit, Seconds(now - p.since).count(),
                  static_cast<unsigned long long>(count), world.time(),
                  static_cast<unsigned long long>(world.frames()),
                  static_cast<unsigned long long>(world.ticks()));
    print(line);
  };
  const auto watch_all = [&] {
    if (options.frame_rate > 0.0) watch(camera, world.frames(), "frames");
    watch(tick, world.ticks(), "world updates");
  };
  const int signal =
      cranepick::WaitForTerminationSignal(signals, std::chrono::milliseconds(200), [&watch_all] {
        watch_all();
        return true;
      });
  watch_all();  // after the signal's wait too, as after every other
  dds.Stop();
  world.Stop();
  char summary[160];
  // The camera's achieved rate in simulated time: below --frame-rate when rendering (two eyes and
  // the matcher with stereo depth) cannot keep up at this --speed.
  const double frame_hz =
      world.time() > 0.0 ? static_cast<double>(world.frames()) / world.time() : 0.0;
  std::snprintf(summary, sizeof summary,
                "stopped (%s) t=%.3f frames=%llu frame_rate_hz=%.2f logs_left=%d",
                signal == SIGTERM ? "SIGTERM" : "SIGINT", world.time(),
                static_cast<unsigned long long>(world.frames()), frame_hz, world.logs_left());
  print(summary);
  return 0;
}

std::atomic<bool> g_stop_experiment{false};

extern "C" void StopExperiment(int /*signal*/) { g_stop_experiment = true; }

/// `crane-sim run`: the experiment, its report folder and the summary line. SIGINT and SIGTERM
/// stop it with its children (graspd, world, sequencer), which the runner ends by their PIDs.
int RunExperimentCommand(ExperimentOptions options, const std::string& command) {
  struct sigaction action {};
  action.sa_handler = StopExperiment;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  options.stop = &g_stop_experiment;
  const std::filesystem::path bin = std::filesystem::read_symlink("/proc/self/exe").parent_path();
  options.crane_sim = bin / "crane-sim";
  options.graspd = bin / "graspd";
  options.sequencer = bin / "crane-sequencer";
  options.crane_view = bin / "crane-view";
  if (const char* uri = std::getenv("CYCLONEDDS_URI"); uri != nullptr && *uri != '\0') {
    options.cyclonedds_uri = uri;
  } else if (std::filesystem::is_regular_file("deploy/cyclonedds/loopback.xml")) {
    // DDS stays on loopback unless the caller chose a profile (DESIGN.md section 4).
    options.cyclonedds_uri =
        "file://" + std::filesystem::absolute("deploy/cyclonedds/loopback.xml").string();
  }
  if (options.out.empty()) {
    const std::time_t now = std::time(nullptr);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&now));
    options.out = std::filesystem::path("build/reports") / (std::string("run-") + stamp);
  }
  const auto start = std::chrono::steady_clock::now();
  const std::vector<RunRecord> runs = RunExperiment(options, [start](const std::string& line) {
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "[%6.0f s] %s\n", s, line.c_str());
  });
  WriteReport(options.out, command, runs);
  for (const RunRecord& run : runs) {
    const TableRow row = Tally(run);
    std::printf(
        "run %d: attempts=%d inaccurate_detection=%d physical_failure=%d success_rate=%.4f "
        "logs_left=%d end=%s\n",
        run.run + 1, row.attempts, row.inaccurate_detection, row.physical_failure,
        row.success_rate(), row.logs_left, run.end.reason.c_str());
  }
  std::printf("report: %s\n", (options.out / "report.md").c_str());
  std::printf("%s\n", SummaryLine(runs).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cranepick's synthetic world: log piles seen by the ceiling RGB-D camera."};
  app.require_subcommand(1);

  WorldOptions dataset_world;
  std::string dataset_out;
  int scenes = 0;
  std::uint64_t dataset_seed = 1;
  int threads = 0;
  CLI::App* dataset = app.add_subcommand(
      "dataset", "write a synthetic dataset in the OCID_grasp layout (docs/sim.md)");
  dataset->add_option("--out", dataset_out, "new dataset directory")->required();
  dataset->add_option("--scenes", scenes, "number of scenes")
      ->required()
      ->check(CLI::PositiveNumber);
  dataset->add_option("--seed", dataset_seed, "dataset seed")->capture_default_str();
  dataset->add_option("--threads", threads, "worker threads (0: one per core)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  dataset_world.AddTo(*dataset);

  WorldOptions render_world;
  std::string render_out;
  std::uint64_t render_seed = 1;
  bool ideal = false;
  CLI::App* render =
      app.add_subcommand("render",
                         "render one scene with pictures of its ground truth (ground_truth.png, "
                         "depth_colour.png)");
  render->add_option("--out", render_out, "output directory")->required();
  render->add_option("--seed", render_seed, "scene seed")->capture_default_str();
  render->add_flag("--ideal", ideal, "an ideal sensor: exact depth, no noise or vignetting");
  render_world.AddTo(*render);

  WorldServerOptions world_options;
  int domain = 0;
  std::string crane_file = world_options.crane_file.string();
  std::string world_camera = world_options.camera_file.string();
  std::string world_sequencer = world_options.sequencer_file.string();
  bool ideal_camera = false;
  CLI::App* world = app.add_subcommand(
      "world",
      "the simulated cell: emulated PLC on Modbus/TCP driving the crane, pile, container, ceiling "
      "camera on DDS camera/rgbd, world events on sim/world_events (docs/sim.md)");
  world->add_option("--config", crane_file, "crane model YAML (with its hydraulics section)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  world->add_option("--camera", world_camera, "camera YAML (intrinsics, X_WC, sensor)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  world->add_option("--sequencer", world_sequencer, "sequencer YAML (cell: container; park)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  world->add_option("--seed", world_options.seed, "pile seed")->capture_default_str();
  world->add_option("--logs", world_options.logs, "logs dropped on the pile")
      ->check(CLI::Range(1, 255))
      ->capture_default_str();
  world->add_option("--speed", world_options.speed, "simulated time per real time")
      ->check(CLI::Range(0.01, 100.0))
      ->capture_default_str();
  world->add_option("--port", world_options.port, "Modbus/TCP port (0: any free)")
      ->capture_default_str();
  world
      ->add_option("--listen", world_options.address,
                   "address the PLC's Modbus/TCP server binds (loopback unless told otherwise: "
                   "another only inside a test's network namespace or on the crane LAN)")
      ->capture_default_str();
  std::string world_dds_security;
  world->add_option("--dds-security", world_dds_security,
                    "DDS Security participant folder (cranepick-pki enrol; docs/security.md)");
  world->add_option("--domain", domain, "DDS domain id")
      ->check(CLI::Range(0, 232))
      ->capture_default_str();
  world
      ->add_option("--frame-rate", world_options.frame_rate,
                   "camera frames per simulated second (0: no camera)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  world->add_flag("--ideal-camera", ideal_camera,
                  "an ideal sensor: exact depth, no noise or vignetting");

  ExperimentOptions experiment;
  std::string experiment_out;
  bool no_sanity_checks = false;
  CLI::App* run = app.add_subcommand("run",
                                     "the closed-loop experiment (paper section 5.3): world, "
                                     "graspd and crane-sequencer as separate "
                                     "processes over loopback DDS and Modbus/TCP, N piles to the "
                                     "end, Table 3 and a report folder");
  bool view = false;
  int view_port = 8088;
  run->add_option("--runs", experiment.runs, "piles to pick")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  run->add_option("--max-logs", experiment.max_logs, "logs per pile, at most")
      ->check(CLI::Range(1, 60))
      ->capture_default_str();
  run->add_option("--min-logs", experiment.min_logs, "logs per pile, at least (0: max-logs - 3)")
      ->check(CLI::Range(0, 60))
      ->capture_default_str();
  run->add_option("--seed", experiment.seed, "experiment seed (piles and their sizes)")
      ->capture_default_str();
  run->add_option("--speed", experiment.speed, "simulated time per real time")
      ->check(CLI::Range(0.1, 100.0))
      ->capture_default_str();
  run->add_option("--frame-rate", experiment.frame_rate_hz, "camera frames per simulated second")
      ->check(CLI::Range(0.05, 30.0))
      ->capture_default_str();
  run->add_option("--run-timeout", experiment.run_timeout_s, "wall-clock limit of one run, s")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  run->add_option("--domain", experiment.domain, "DDS domain (default: from the process id)")
      ->check(CLI::Range(0, 232));
  run->add_option("--dds-security-site", experiment.dds_security_site,
                  "a cranepick-pki site whose participants graspd, sequencer and world run the "
                  "experiment under DDS Security (docs/security.md)");
  run->add_option("--out", experiment_out, "report folder (default build/reports/run-<time>)");
  run->add_option("--model", experiment.model_dir, "model folder for graspd")
      ->capture_default_str();
  run->add_option("--crane", experiment.crane_config, "crane model YAML")->capture_default_str();
  run->add_option("--camera", experiment.camera_config, "camera YAML")->capture_default_str();
  run->add_option("--sequencer", experiment.sequencer_config, "sequencer YAML")
      ->capture_default_str();
  run->add_option("--graspd", experiment.graspd_config, "graspd YAML")->capture_default_str();
  run->add_flag("--view", view, "also start crane-view, the live page (docs/view.md)");
  run->add_option("--view-port", view_port, "crane-view's port on 127.0.0.1 (0: any free one)")
      ->capture_default_str()
      ->check(CLI::Range(0, 65535));
  run->add_flag("--no-sanity-checks", no_sanity_checks,
                "the sequencer takes candidates without the segmentation sanity checks");

  CLI11_PARSE(app, argc, argv);
  try {
    if (run->parsed()) {
      experiment.out = experiment_out;
      experiment.sanity_checks = !no_sanity_checks;
      experiment.view_port = view ? view_port : -1;
      std::string command = "crane-sim";
      for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
      return RunExperimentCommand(experiment, command);
    }
    if (dataset->parsed())
      return RunDataset(dataset_world, dataset_out, scenes, dataset_seed, threads);
    if (world->parsed()) {
      world_options.crane_file = crane_file;
      world_options.camera_file = world_camera;
      world_options.sequencer_file = world_sequencer;
      world_options.sensor_effects = !ideal_camera;
      return RunWorld(world_options, domain, world_dds_security);
    }
    return RunRender(render_world, render_out, render_seed, ideal);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crane-sim: %s\n", e.what());
    return 1;
  }
}
