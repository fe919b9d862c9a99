#include "sim/experiment/experiment_runner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "common/format.h"
#include "common/process.h"

namespace cranepick::sim {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;

/// Reads the lines a growing log has gained since the last call.
class LogFollower {
 public:
  explicit LogFollower(std::filesystem::path path) : path_(std::move(path)) {}

  std::vector<std::string> NewLines() {
    std::vector<std::string> lines;
    std::ifstream in(path_);
    in.seekg(offset_);
    for (std::string line; std::getline(in, line);) {
      if (in.eof()) break;  // a line still being written: read it next time
      offset_ += static_cast<std::streamoff>(line.size() + 1);
      lines.push_back(line);
    }
    return lines;
  }

 private:
  std::filesystem::path path_;
  std::streamoff offset_ = 0;
};

/// The sequencer's --report JSON, read once per run: the parsed document, or the reason there is
/// none (no file: the sequencer ended without writing it; or it does not parse).
struct SequencerReport {
  std::optional<nlohmann::json> json;
  std::string problem;
};

SequencerReport ReadSequencerReport(const std::filesystem::path& path) {
  SequencerReport report;
  std::ifstream in(path);
  if (!in) {
    report.problem = "no report";
    return report;
  }
  try {
    report.json = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    report.problem = path.string() + ": unreadable sequencer report (" + e.what() + ")";
  }
  return report;
}

/// The end of the run as the sequencer's report gives it.
RunEnd ReadEnd(const SequencerReport& report, std::optional<int> exit_code) {
  RunEnd end;
  if (!report.json) {
    if (report.problem != "no report") {
      end.reason = report.problem;
    } else {
      end.reason = exit_code ? "sequencer exited with code " + std::to_string(*exit_code) +
                                   " without a report"
                             : "timeout";
    }
    return end;
  }
  try {
    end.reason = report.json->at("end").get<std::string>();
    const std::string detail = report.json->value("detail", "");
    if (!detail.empty() && end.reason != "no_grasp") end.reason += ": " + detail;
  } catch (const std::exception& e) {
    end.reason = std::string("sequencer report without its end: ") + e.what();
  }
  return end;
}

/// The soak figures (issue 19): the resident sets of the experiment's daemons (graspd, and
/// crane-view when it runs: one process each for the whole experiment) and of each run's world and
/// sequencer, sampled with the run's 500 ms monitoring loop into `rss.tsv`. A daemon's warm-up is
/// the first run (its pools and the allocator's arenas grow there); a world's or sequencer's is its
/// run until the first grasp. graspd's resident set swings by ~12 MB with each request (buffers
/// freed and taken again); its floor, the least of a run's samples (graspd idle, its freed memory
/// returned after a second without requests), is what it holds between requests plus the heap's
/// fragmentation, which differs from pile to pile by up to 13 MB. Printed: the floor's growth (the
/// least floor of the last third of the runs after warm-up minus the least of the first third;
/// with one run after warm-up both are that run's), the same with medians, end minus warm, and the
/// growth of the level each daemon rests at (RestLevelKb, RestGrowthKb: a single sample is often a
/// moment, not a level, and the floors scatter by ±2 MB from it; docs/reliability.md "Soak").
class ResidentLog {
 public:
  explicit ResidentLog(const std::filesystem::path& path) : tsv_(path), path_(path) {
    tsv_ << "t_s\trun\tgrasps\tgraspd_kb\tworld_kb\tsequencer_kb\tview_kb\n";
    if (!tsv_) throw std::runtime_error("cannot write " + path.string());
  }

  /// The processes of one sample; `view` 0 when crane-view does not run.
  struct Pids {
    pid_t graspd = 0;
    pid_t world = 0;
    pid_t sequencer = 0;
    pid_t view = 0;
  };

  /// One sample; `grasps` counts the experiment's grasp attempts so far, `grasps_in_run` this
  /// run's.
  void Sample(int run, int grasps, int grasps_in_run, const Pids& pids) {
    const long g = ResidentKb(pids.graspd).value_or(0);
    const long w = ResidentKb(pids.world).value_or(0);
    const long q = ResidentKb(pids.sequencer).value_or(0);
    const long v = pids.view > 0 ? ResidentKb(pids.view).value_or(0) : 0;
    tsv_ << Fixed(std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(),
                  1)
         << '\t' << run + 1 << '\t' << grasps << '\t' << g << '\t' << w << '\t' << q << '\t' << v
         << '\n';
    graspd_.Add(run, grasps, g);
    view_.Add(run, grasps, v);
    if (grasps_in_run == 0) return;
    if (w > 0) run_world_.Add(w);
    if (q > 0) run_sequencer_.Add(q);
  }

  /// A daemon's figures of one run: the least sample and the level it rested at (nullopt without
  /// a sample, or without one held for a second).
  struct RunFigures {
    std::optional<long> floor_kb;
    std::optional<long> rest_kb;
  };

  /// Closes a run's figures (its world's and sequencer's growth, each daemon's floor and rest
  /// level) and returns graspd's.
  RunFigures EndRun() {
    view_.EndRun();
    world_growth_kb_ = std::max(world_growth_kb_, run_world_.Growth());
    sequencer_growth_kb_ = std::max(sequencer_growth_kb_, run_sequencer_.Growth());
    run_world_ = {};
    run_sequencer_ = {};
    return graspd_.EndRun();
  }

  /// One line of figures ("resident: graspd_warm_kb=… …"; crane-view's after graspd's when it
  /// ran). With one run there is no warm-up: warm is a daemon's last sample, both floors are that
  /// run's, and no grasp counts as after it.
  std::string Summary() const {
    const std::vector<long>& all_floors = graspd_.floors_kb;
    // The first run is graspd's warm-up; without a run after it, both are its floor.
    const std::vector<long> floors =
        all_floors.size() > 1 ? std::vector<long>(all_floors.begin() + 1, all_floors.end())
                              : std::vector<long>{all_floors.empty() ? 0 : all_floors.front()};
    const std::size_t third = std::max<std::size_t>(1, floors.size() / 3);
    const auto first = floors.begin();
    const auto last_third = floors.end() - static_cast<std::ptrdiff_t>(third);
    const long floor_warm = *std::min_element(first, first + static_cast<std::ptrdiff_t>(third));
    const long floor_end = *std::min_element(last_third, floors.end());
    const long median_growth =
        UpperMedian(floors, floors.size() - third, floors.size()) - UpperMedian(floors, 0, third);
    std::string line =
        "resident: graspd_warm_kb=" + std::to_string(graspd_.Warm()) +
        " graspd_end_kb=" + std::to_string(graspd_.end_kb) +
        " graspd_growth_kb=" + std::to_string(graspd_.end_kb - graspd_.Warm()) +
        " graspd_max_kb=" + std::to_string(graspd_.max_kb) +
        " graspd_floor_warm_kb=" + std::to_string(floor_warm) +
        " graspd_floor_end_kb=" + std::to_string(floor_end) +
        " graspd_floor_growth_kb=" + std::to_string(floor_end - floor_warm) +
        " graspd_floor_median_growth_kb=" + std::to_string(median_growth) +
        " graspd_rest_growth_kb=" + std::to_string(RestGrowthKb(graspd_.rest_kb)) +
        " graspd_rest_levels=" + std::to_string(graspd_.rest_kb.size()) + " grasps_after_warmup=" +
        std::to_string(graspd_.warm_kb ? graspd_.grasps - graspd_.grasps_at_warm : 0);
    if (view_.max_kb > 0) {
      line += " view_warm_kb=" + std::to_string(view_.Warm()) +
              " view_end_kb=" + std::to_string(view_.end_kb) +
              " view_max_kb=" + std::to_string(view_.max_kb) +
              " view_rest_growth_kb=" + std::to_string(RestGrowthKb(view_.rest_kb)) +
              " view_rest_levels=" + std::to_string(view_.rest_kb.size());
    }
    return line + " world_growth_max_kb=" + std::to_string(world_growth_kb_) +
           " sequencer_growth_max_kb=" + std::to_string(sequencer_growth_kb_) +
           " samples=" + path_.filename().string();
  }

 private:
  /// An experiment-long process: its first sample after the warm-up run, its last and greatest,
  /// the samples of the run in progress, and per run its floor and (after warm-up) rest level.
  struct Daemon {
    std::optional<long> warm_kb;
    int grasps_at_warm = 0;
    int grasps = 0;
    long end_kb = 0;
    long max_kb = 0;
    std::vector<long> run_kb;     // the samples of the run in progress
    std::vector<long> floors_kb;  // each run's least sample, the warm-up's first
    std::vector<long> rest_kb;    // each run's rest level after warm-up, where it rested

    void Add(int run, int grasps_so_far, long kb) {
      if (kb <= 0) return;  // not running, or gone
      if (run > 0 && !warm_kb) {
        warm_kb = kb;
        grasps_at_warm = grasps_so_far;
      }
      end_kb = kb;
      max_kb = std::max(max_kb, kb);
      run_kb.push_back(kb);
      grasps = grasps_so_far;
    }
    RunFigures EndRun() {
      const std::vector<long> samples = std::exchange(run_kb, {});
      RunFigures figures;
      if (!samples.empty()) {
        figures.floor_kb = *std::min_element(samples.begin(), samples.end());
        floors_kb.push_back(*figures.floor_kb);
      }
      figures.rest_kb = RestLevelKb(samples);
      // The first run is the warm-up: warm is set from the first sample after it.
      if (figures.rest_kb && warm_kb) rest_kb.push_back(*figures.rest_kb);
      return figures;
    }
    /// Warm, or with one run (no warm-up behind it) the last sample.
    long Warm() const { return warm_kb.value_or(end_kb); }
  };

  /// A run-long process: its first sample after warm-up and its last.
  struct Span {
    std::optional<long> first_kb;
    long last_kb = 0;
    void Add(long kb) {
      if (!first_kb) first_kb = kb;
      last_kb = kb;
    }
    long Growth() const { return first_kb ? last_kb - *first_kb : 0; }
  };

  std::ofstream tsv_;
  std::filesystem::path path_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  Daemon graspd_;
  Daemon view_;
  Span run_world_;
  Span run_sequencer_;
  long world_growth_kb_ = 0;
  long sequencer_growth_kb_ = 0;
};

/// How many detections graspd has recorded in `records` so far.
int RecordedRequests(const std::filesystem::path& records) {
  int count = 0;
  if (!std::filesystem::is_directory(records)) return 0;
  for (const auto& entry : std::filesystem::directory_iterator(records)) {
    count += entry.path().extension() == ".json" ? 1 : 0;
  }
  return count;
}

/// Gives each attempt the overlay of the detection it came from: the sequencer's report says
/// which detection each attempt used and how many requests each detection took; graspd numbered
/// its records in the order it answered, from `first_record` on in this run.
void AttachOverlays(std::vector<AttemptRecord>& attempts, const SequencerReport& sequencer,
                    const std::filesystem::path& records, int first_record,
                    const std::filesystem::path& out, const std::filesystem::path& run_dir) {
  if (!sequencer.json) return;
  const nlohmann::json& report = *sequencer.json;
  std::vector<int> last_request;  // per detection: the record number of the request it used
  int request = first_record;
  for (const auto& detection : report.value("detections", nlohmann::json::array())) {
    request += detection.value("requests", 1);
    last_request.push_back(request);
  }
  for (AttemptRecord& a : attempts) {
    for (const auto& s : report.value("attempts", nlohmann::json::array())) {
      if (s.value("number", -1) != a.commanded_attempt) continue;
      const int d = s.value("detection", -1);
      if (d < 0 || d >= static_cast<int>(last_request.size())) break;
      char name[32];
      std::snprintf(name, sizeof name, "request-%06d.png",
                    last_request[static_cast<std::size_t>(d)]);
      const std::filesystem::path target =
          run_dir / ("attempt-" + std::to_string(a.attempt) + ".png");
      std::error_code error;
      std::filesystem::copy_file(records / name, target,
                                 std::filesystem::copy_options::overwrite_existing, error);
      if (!error) a.overlay = std::filesystem::relative(target, out).string();
      break;
    }
  }
}

}  // namespace

std::vector<int> PileSizes(const ExperimentOptions& options) {
  const int max_logs = std::max(options.max_logs, 1);
  const int min_logs =
      options.min_logs > 0 ? std::min(options.min_logs, max_logs) : std::max(1, max_logs - 3);
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> count(min_logs, max_logs);
  std::vector<int> sizes(static_cast<std::size_t>(std::max(options.runs, 0)));
  for (int& n : sizes) n = count(rng);
  return sizes;
}

std::uint64_t PileSeed(std::uint64_t seed, int run) {
  return seed * 1000 + static_cast<std::uint64_t>(run);
}

std::vector<RunRecord> RunExperiment(const ExperimentOptions& options,
                                     const std::function<void(const std::string&)>& progress) {
  if (options.cyclonedds_uri.empty()) {
    throw std::runtime_error(
        "CYCLONEDDS_URI is not set: give the loopback profile (deploy/cyclonedds/loopback.xml)");
  }
  for (const auto& [name, path] : {std::pair{"crane-sim", options.crane_sim},
                                   {"graspd", options.graspd},
                                   {"crane-sequencer", options.sequencer}}) {
    if (access(path.c_str(), X_OK) != 0)
      throw std::runtime_error(path.string() + ": no " + name + " binary here");
  }
  for (const auto& path : {options.crane_config, options.camera_config, options.sequencer_config,
                           options.graspd_config}) {
    if (!std::filesystem::is_regular_file(path))
      throw std::runtime_error(path.string() + ": no such config file");
  }
  if (!std::filesystem::is_regular_file(options.model_dir / "manifest.json")) {
    throw std::runtime_error(options.model_dir.string() +
                             ": no model (manifest.json) in this folder");
  }
  if (!(options.speed > 0.0)) throw std::runtime_error("--speed must be positive");
  if (std::filesystem::exists(options.out / "report.md")) {
    throw std::runtime_error(options.out.string() +
                             ": holds a report already; choose another --out");
  }
  std::filesystem::create_directories(options.out);

  const int domain = options.domain >= 0 ? options.domain : 1 + static_cast<int>(getpid() % 200);
  const ChildOptions env{.environment = {"CYCLONEDDS_URI=" + options.cyclonedds_uri}};
  const std::string domain_text = std::to_string(domain);
  const std::string speed_text = Fixed(options.speed, 3);
  const std::filesystem::path records = options.out / "graspd-records";

  // Under DDS Security each child joins as its own participant of the site (docs/security.md).
  const auto identity = [&options](const std::string& name) -> std::vector<std::string> {
    if (options.dds_security_site.empty()) return {};
    return {"--dds-security", (options.dds_security_site / "participants" / name).string()};
  };
  std::vector<std::string> graspd_args = {
      "--config", options.graspd_config.string(), "--domain", domain_text,     "--source", "dds",
      "--model",  options.model_dir.string(),     "--record", records.string()};
  for (std::string& a : identity("graspd")) graspd_args.push_back(std::move(a));
  ChildProcess graspd(options.graspd, graspd_args, options.out / "graspd.log", env);
  progress("graspd started (pid " + std::to_string(graspd.pid()) + ", DDS domain " + domain_text +
           ")");
  WaitForLine(graspd, "ready:", seconds(120));
  progress("graspd ready");
  // The operator's page, for the whole experiment, when asked (it reads; it changes nothing).
  std::optional<ChildProcess> view;
  if (options.view_port >= 0) {
    std::vector<std::string> view_args = {"--config", options.view_config.string(),
                                          "--domain", domain_text,
                                          "--port",   std::to_string(options.view_port)};
    for (std::string& a : identity("view")) view_args.push_back(std::move(a));
    view.emplace(options.crane_view, view_args, options.out / "crane-view.log", env);
    const std::string line = WaitForLine(*view, "crane-view: serving ", seconds(30));
    // "crane-view: serving http://127.0.0.1:8088/ (DDS domain 7)": the address is the third word.
    const std::size_t from = line.find("http://");
    progress("crane-view: open " + line.substr(from, line.find(' ', from) - from) +
             " in a browser");
  }

  const std::vector<int> sizes = PileSizes(options);
  std::vector<RunRecord> runs;
  ResidentLog resident(options.out / "rss.tsv");
  int grasps = 0;
  for (int r = 0; r < options.runs; ++r) {
    RunRecord run;
    run.run = r;
    run.seed = static_cast<int>(PileSeed(options.seed, r));
    run.logs = sizes[static_cast<std::size_t>(r)];
    run.camera_hz_asked = options.frame_rate_hz;
    const std::filesystem::path dir = options.out / ("run-" + std::to_string(r + 1));
    std::filesystem::create_directories(dir);
    const auto wall_start = std::chrono::steady_clock::now();

    const int first_record = RecordedRequests(records);
    const int port = FreeLoopbackPort();
    std::vector<std::string> world_args = {"world",
                                           "--config",
                                           options.crane_config.string(),
                                           "--camera",
                                           options.camera_config.string(),
                                           "--sequencer",
                                           options.sequencer_config.string(),
                                           "--seed",
                                           std::to_string(run.seed),
                                           "--logs",
                                           std::to_string(run.logs),
                                           "--speed",
                                           speed_text,
                                           "--port",
                                           std::to_string(port),
                                           "--domain",
                                           domain_text,
                                           "--frame-rate",
                                           Fixed(options.frame_rate_hz, 3)};
    for (std::string& a : identity("world")) world_args.push_back(std::move(a));
    ChildProcess world(options.crane_sim, world_args, dir / "world.log", env);
    WaitForLine(world, "crane-sim world: ready", seconds(60));
    // DDS discovery between the new world and graspd, and the first camera frames reaching graspd,
    // take a moment; the sequencer's first request would otherwise find no frame.
    std::this_thread::sleep_for(seconds(3));
    std::vector<std::string> sequencer_args = {"--config", options.sequencer_config.string(),
                                               "--crane",  options.crane_config.string(),
                                               "--plc",    "127.0.0.1:" + std::to_string(port),
                                               "--domain", domain_text,
                                               "--speed",  speed_text,
                                               "--run-id", "run-" + std::to_string(r + 1),
                                               "--report", (dir / "sequencer.json").string()};
    if (!options.sanity_checks) sequencer_args.emplace_back("--no-sanity-checks");
    for (std::string& a : identity("sequencer")) sequencer_args.push_back(std::move(a));
    ChildProcess sequencer(options.sequencer, sequencer_args, dir / "sequencer.log", env);
    progress("run " + std::to_string(r + 1) + "/" + std::to_string(options.runs) + ": seed " +
             std::to_string(run.seed) + ", " + std::to_string(run.logs) + " logs");

    LogFollower follower(dir / "world.log");
    std::vector<WorldEventLine> events;
    const auto follow = [&] {
      for (const std::string& line : follower.NewLines()) {
        if (const std::optional<WorldStopLine> stop = ParseWorldStopLine(line)) {
          run.camera_hz = stop->frame_rate_hz;
          continue;
        }
        const std::optional<WorldEventLine> event = ParseWorldEventLine(line);
        if (!event) continue;
        events.push_back(*event);
        progress("run " + std::to_string(r + 1) + ": " + (event->grasp ? "grasp " : "release ") +
                 (event->grasp ? event->outcome + " (commanded: " + event->ideal + ")"
                               : std::string(event->in_container ? "in the container"
                                                                 : "outside the container")) +
                 ", " + std::to_string(event->logs_left) + " logs left, t=" + Fixed(event->t, 1) +
                 " s");
      }
    };
    std::optional<int> exit_code;
    const auto deadline =
        wall_start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(options.run_timeout_s));
    const auto run_grasps = [&events] {
      return static_cast<int>(std::count_if(events.begin(), events.end(),
                                            [](const WorldEventLine& e) { return e.grasp; }));
    };
    while (!(exit_code = sequencer.WaitFor(milliseconds(500)))) {
      follow();
      resident.Sample(r, grasps + run_grasps(), run_grasps(),
                      {.graspd = graspd.pid(),
                       .world = world.pid(),
                       .sequencer = sequencer.pid(),
                       .view = view ? view->pid() : 0});
      if (options.stop != nullptr && options.stop->load()) {
        throw std::runtime_error("stopped by a signal during run " + std::to_string(r + 1) +
                                 "; every child process was stopped");
      }
      if (!graspd.Running())
        throw std::runtime_error("graspd died during run " + std::to_string(r + 1) + "; see " +
                                 graspd.log().string());
      if (view && !view->Running())
        throw std::runtime_error("crane-view died during run " + std::to_string(r + 1) + "; see " +
                                 view->log().string());
      if (std::chrono::steady_clock::now() > deadline) {
        progress("run " + std::to_string(r + 1) +
                 ": wall-clock limit reached, stopping the sequencer");
        sequencer.Stop();
        break;
      }
    }
    // The world may report the last release a moment after the sequencer has ended.
    std::this_thread::sleep_for(milliseconds(300));
    world.Stop();
    follow();
    const auto graspd_figures = resident.EndRun();
    grasps += run_grasps();

    run.attempts = AttemptsFromEvents(events);
    for (AttemptRecord& a : run.attempts) a.run = r;
    const SequencerReport report = ReadSequencerReport(dir / "sequencer.json");
    AttachOverlays(run.attempts, report, records, first_record, options.out, dir);
    run.end = ReadEnd(report, exit_code);
    run.end.logs_left = events.empty() ? run.logs : events.back().logs_left;
    const TableRow row = Tally(run);
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    progress("run " + std::to_string(r + 1) + " ended (" + run.end.reason + "): attempts=" +
             std::to_string(row.attempts) + " successes=" + std::to_string(row.successes) +
             " logs_left=" + std::to_string(run.end.logs_left) +
             " camera_hz=" + (run.camera_hz ? Fixed(*run.camera_hz, 2) : std::string("?")) +
             " in " + Fixed(wall_s, 0) + " s" +
             (graspd_figures.floor_kb
                  ? " graspd_floor_kb=" + std::to_string(*graspd_figures.floor_kb)
                  : "") +
             (graspd_figures.rest_kb ? " graspd_rest_kb=" + std::to_string(*graspd_figures.rest_kb)
                                     : ""));
    runs.push_back(std::move(run));
  }
  progress(resident.Summary());
  if (view) view->Stop();
  graspd.Stop();
  return runs;
}

}  // namespace cranepick::sim
