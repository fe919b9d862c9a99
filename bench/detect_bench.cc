// detect-bench: the detection service end to end against the bare PyTorch forward of the same
// model on the same frames, in one run. Prints figures; never passes or
// fails on them.
//
//   detect-bench --model DIR [--frames N] [--threads T] [--convolution C] [--inline] [--domain D]
//                [--seed S] [--dds-security] [--graspd PATH] [--idle-s G] [--coarse-masks]
//
// 1. Renders N crane-sim scenes (5…10 logs, 640x480) into a scratch directory.
// 2. Starts graspd (--model DIR, --threads T, and --convolution C where given) over loopback DDS
//    in domain D, and prints graspd's ready line (it names the convolution); with the default dds
//    frame source each frame is published on camera/rgbd before its request, as the camera does;
//    with --inline it travels in the request. --dds-security: graspd and the bench join as
//    participants of a throwaway cranepick-pki site (docs/security.md), with --inline.
// 3. e2e: request written to reply taken, measured by the client (DetectClient::Detect), after two
//    untimed warm-up requests; dds_overhead = e2e − the pipeline time graspd reports for that
//    request (reply timing.pipeline_ms), split into dds_in_graspd (the reply's service_ms minus the
//    pipeline: queue, frame fetch, the reply's encoding) and dds_wire (e2e minus service_ms: the
//    client's encoding and write, both DDS hops, graspd's dds_write, the client's take and
//    decoding); instances = instance masks computed per frame. --idle-s G: the client waits G s
//    before each frame's send, so that every timed request finds graspd idle that long (the
//    worker returns freed memory after memory.trim_when_idle_s; docs/service.md): what the first
//    request after a pause costs, as every detection of the closed loop finds graspd.
// 4. torch_forward: bench/torch_forward.py --serve in /usr/bin/python3 (started with graspd, the
//    model loaded once), T torch threads, the same number of instance-head runs per frame; each
//    frame goes to graspd and then to PyTorch before the next, so that both sides see the
//    machine in the same state. ratio = e2e p50 / torch_forward p50.
// 5. ddsperf_rtt: `ddsperf ping`/`pong` round trip on loopback in domain D + 1 (3 s), back to
//    back; ddsperf_rtt_5hz: the same at 5 pings a second (5 s), each finding both sides idle as
//    a detection request finds graspd.
//
// Ends with (one line; "nan" for a figure that could not be measured):
// detect-bench: e2e_p50_ms=T e2e_p95_ms=T torch_forward_p50_ms=T ratio=R dds_overhead_p50_ms=T
// dds_in_graspd_p50_ms=T dds_wire_p50_ms=T ddsperf_rtt_p50_ms=T ddsperf_rtt_5hz_p50_ms=T
// instances=K idle_s=G

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "bench/pki_site.h"
#include "common/process.h"
#include "common/temp_dir.h"
#include "messaging/camera_topic.h"
#include "messaging/detect_client.h"
#include "service/frame_source.h"
#include "tests/build_paths.h"

namespace {

namespace fs = std::filesystem;
using namespace cranepick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

/// How the bench starts a program: looked up in PATH, this process's environment, stdin and
/// stdout as pipes or not, SIGKILL on destruction if still running.
ChildOptions BenchChild(bool pipes) {
  return {.environment = {},
          .search_path = true,
          .pipes = pipes,
          .destroy_grace = std::chrono::milliseconds::zero()};
}

/// A child process with stdout and stderr in a file; SIGKILL on destruction if still running.
class Child {
 public:
  Child(const std::vector<std::string>& argv, const fs::path& log)
      : child_(argv[0], {argv.begin() + 1, argv.end()}, log, BenchChild(false)) {}

  bool Running() { return child_.Running(); }
  /// The exit code, -1 after a signal; a child that has not exited after 10 minutes is killed
  /// and named (ChildProcess::Wait).
  int Wait() {
    child_.Wait(std::chrono::minutes(10));
    const int status = child_.wait_status();
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  void Signal(int signal) const { child_.Signal(signal); }

 private:
  ChildProcess child_;
};

/// A child process that answers line by line: its stdin and stdout are pipes to this process,
/// its stderr goes to a file. SIGKILL on destruction if still running.
class LineChild {
 public:
  LineChild(const std::vector<std::string>& argv, const fs::path& log)
      : child_(argv[0], {argv.begin() + 1, argv.end()}, log, BenchChild(true)) {}

  /// Sends one line and returns the child's next line of output (without its newline), or
  /// nothing when the child ended instead.
  std::optional<std::string> Ask(const std::string& line) {
    if (std::fprintf(child_.input(), "%s\n", line.c_str()) < 0 ||
        std::fflush(child_.input()) != 0) {
      return std::nullopt;
    }
    return ReadLine();
  }
  std::optional<std::string> ReadLine() {
    std::string text;
    for (int c = std::fgetc(child_.output()); c != EOF; c = std::fgetc(child_.output())) {
      if (c == '\n') return text;
      text.push_back(static_cast<char>(c));
    }
    return std::nullopt;
  }

 private:
  ChildProcess child_;
};

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Runs a program to its end; returns its exit code and output.
std::pair<int, std::string> Run(const std::vector<std::string>& argv, const fs::path& log) {
  Child child(argv, log);
  const int code = child.Wait();
  return {code, ReadText(log)};
}

double Percentile(std::vector<double> values, double p) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return std::isnan(v); }),
               values.end());
  if (values.empty()) return kNan;
  std::sort(values.begin(), values.end());
  const double rank = p / 100.0 * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (rank - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

std::string Figure(double v, int decimals = 1) {
  if (std::isnan(v)) return "nan";
  char text[32];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

/// The p50 round trip from `ddsperf ping` against a `ddsperf pong` in domain `domain`, ms:
/// back to back (`rate` empty), or at `rate` ("5Hz"), when every ping finds both sides idle as
/// a detection request does (0.12 ms against 0.03 ms back to back on the dev machine).
double DdsperfRttMs(std::uint32_t domain, const std::string& rate, const fs::path& scratch) {
  const std::string id = std::to_string(domain);
  const std::string tag = rate.empty() ? "" : "-" + rate;
  Child pong({"ddsperf", "-i", id, "-D", "8", "pong", "waitset"},
             scratch / ("ddsperf-pong" + tag + ".log"));
  std::this_thread::sleep_for(300ms);
  std::vector<std::string> ping = {"ddsperf", "-i", id, "-D", rate.empty() ? "4" : "6", "ping"};
  if (!rate.empty()) ping.push_back(rate);
  ping.push_back("waitset");
  const auto [code, output] = Run(ping, scratch / ("ddsperf-ping" + tag + ".log"));
  pong.Signal(SIGTERM);
  pong.Wait();
  // Per-second lines: "... size 12 mean 51.3us min 19.0us 50% 36.0us 90% ...". The first second
  // includes discovery; the median of the later ones is the figure.
  const std::regex line(R"(size \d+ mean [0-9.]+us min [0-9.]+us 50% ([0-9.]+)us)");
  std::vector<double> medians_us;
  for (auto it = std::sregex_iterator(output.begin(), output.end(), line);
       it != std::sregex_iterator(); ++it) {
    medians_us.push_back(std::stod((*it)[1]));
  }
  if (medians_us.size() > 1) medians_us.erase(medians_us.begin());
  if (code != 0 || medians_us.empty()) {
    std::fprintf(stderr, "detect-bench: ddsperf gave no round trips (exit %d):\n%s\n", code,
                 output.c_str());
    return kNan;
  }
  return Percentile(medians_us, 50) / 1000.0;
}

struct BenchOptions {
  std::string model;
  int frames = 20;
  int threads = 1;
  bool inline_frames = false;
  std::string convolution;
  /// graspd runs the model's mask refiner (and torch_forward times it), as the shipped graspd.yaml
  bool refine_masks = true;
  double idle_s = 0.0;  ///< s graspd idles before each timed request (--idle-s)
  std::uint32_t domain = 225;
  std::uint64_t seed = 2024;
  /// DDS Security (docs/security.md): a throwaway site whose graspd and operator (this bench)
  /// join the domain; inline frames only (the operator role publishes no camera frames).
  bool dds_security = false;
  fs::path site;  ///< made by RunBench when dds_security
  /// The graspd executable: another build's, to compare two graspds on the same machine.
  std::string graspd = (build_tree::BinDir() / "graspd").string();
};

/// The rendered scenes: their file names under dataset/rgb (and depth, scenes) and the frames.
struct BenchFrames {
  fs::path dataset;
  std::vector<fs::path> names;
  std::vector<detection::RgbdFrame> rgbd;
  fs::path rgb(std::size_t i) const { return dataset / "rgb" / names[i]; }
  fs::path depth(std::size_t i) const { return dataset / "depth" / names[i]; }
};

/// Step 1: `frames` crane-sim scenes of 5…10 logs, read back as graspd's frames.
BenchFrames RenderFrames(const BenchOptions& options, const fs::path& scratch) {
  const fs::path bin = build_tree::BinDir();
  const fs::path source = build_tree::SourceDir();
  BenchFrames frames{.dataset = scratch / "frames", .names = {}, .rgbd = {}};
  const auto [code, output] =
      Run({(bin / "crane-sim").string(), "dataset", "--out", frames.dataset.string(), "--scenes",
           std::to_string(options.frames), "--seed", std::to_string(options.seed), "--min-logs",
           "5", "--max-logs", "10", "--camera", (source / "deploy/config/camera.yaml").string(),
           "--sequencer", (source / "deploy/config/sequencer.yaml").string(), "--threads", "1"},
          scratch / "crane-sim.log");
  if (code != 0) throw std::runtime_error("crane-sim dataset failed:\n" + output);
  for (const fs::directory_entry& e : fs::directory_iterator(frames.dataset / "rgb")) {
    frames.names.push_back(e.path().filename());
  }
  std::sort(frames.names.begin(), frames.names.end());
  for (std::size_t i = 0; i < frames.names.size(); ++i) {
    fs::path scene = frames.dataset / "scenes" / frames.names[i];
    scene.replace_extension(".json");
    frames.rgbd.push_back(service::ReadFramePair(frames.rgb(i), frames.depth(i), scene,
                                                 frames.dataset / "camera.yaml"));
  }
  return frames;
}

/// Step 2's command line: graspd on the bench's model, domain, frame source and threads.
std::vector<std::string> GraspdCommand(const BenchOptions& options, const fs::path& model_dir) {
  const fs::path source = build_tree::SourceDir();
  std::vector<std::string> command = {options.graspd,
                                      "--config",
                                      (source / "deploy/config/graspd.yaml").string(),
                                      "--domain",
                                      std::to_string(options.domain),
                                      "--model",
                                      model_dir.string(),
                                      "--source",
                                      options.inline_frames ? "inline" : "dds",
                                      "--threads",
                                      std::to_string(options.threads)};
  if (!options.convolution.empty()) {
    command.insert(command.end(), {"--convolution", options.convolution});
  }
  command.insert(command.end(), {"--refine-masks", options.refine_masks ? "true" : "false"});
  if (options.dds_security) {
    command.insert(command.end(),
                   {"--dds-security", (options.site / "participants" / "graspd").string()});
  }
  return command;
}

/// Waits up to 120 s for graspd's ready line and returns it; throws with its log otherwise.
std::string WaitForGraspdReady(Child& graspd, const fs::path& log) {
  const auto start = Clock::now();
  while (true) {
    const std::string text = ReadText(log);
    if (const std::size_t at = text.find("ready:"); at != std::string::npos) {
      return text.substr(at, text.find('\n', at) - at);
    }
    if (!graspd.Running() || Clock::now() - start > 120s) {
      throw std::runtime_error("graspd did not start:\n" + text);
    }
    std::this_thread::sleep_for(20ms);
  }
}

/// Step 4's PyTorch side: bench/torch_forward.py --serve, the model loaded once, asked frame by
/// frame.
class TorchForward {
 public:
  TorchForward(const fs::path& model_dir, int threads, bool refiner, const fs::path& log)
      : log_(log),
        child_({"/usr/bin/python3", (build_tree::SourceDir() / "bench/torch_forward.py").string(),
                "--model", model_dir.string(), "--serve", "--threads", std::to_string(threads),
                refiner ? "--refiner" : "--no-refiner"},
               log) {}

  /// The forward's time on frame `i` (the first `instances` grasps' masks), ms; NaN (and a line
  /// on stderr) when it failed. Its stages are in stages() afterwards.
  double MsOn(const BenchFrames& frames, std::size_t i, std::size_t instances) {
    const auto answer = child_.Ask(frames.rgb(i).string() + " " + frames.depth(i).string() + " " +
                                   std::to_string(instances));
    std::smatch match;
    if (!answer || !std::regex_search(*answer, match, std::regex(R"(forward_ms=([0-9.]+))"))) {
      std::fprintf(stderr, "detect-bench: torch_forward.py failed on frame %zu: %s\n%s\n", i,
                   answer ? answer->c_str() : "(ended)", ReadText(log_).c_str());
      return kNan;
    }
    stages_ = std::regex_replace(*answer, std::regex(R"(^forward_ms=[0-9.]+ | instances=.*$)"), "");
    return std::stod(match[1]);
  }
  const std::string& stages() const { return stages_; }

 private:
  fs::path log_;
  LineChild child_;
  std::string stages_;
};

/// Steps 3 and 4's figures, one entry a timed frame.
struct Samples {
  std::vector<double> e2e_ms;
  std::vector<double> torch_ms;
  std::vector<double> overhead_ms;
  std::vector<double> in_graspd_ms;  // service_ms − pipeline: queue, frame, reply's encoding
  std::vector<double> wire_ms;       // e2e − service_ms: both DDS hops and the client's side
  std::vector<double> instances;
};

void PrintFrame(std::size_t i, const messaging::DetectReply& reply, double ms, double torch_ms,
                const std::string& torch_stages) {
  const detection::Timing& p = reply.timing.pipeline;
  std::printf(
      "frame %zu: %s e2e_ms=%.1f torch_forward_ms=%.1f pipeline_ms=%.1f dds_overhead_ms=%.2f "
      "(in graspd: queue_ms=%.2f frame_ms=%.2f encode_ms=%.2f service_ms=%.1f; pipeline: "
      "preprocess_ms=%.1f "
      "trunk_ms=%.1f proposals_ms=%.1f grasp_head_ms=%.1f instance_ms=%.1f checks_ms=%.1f; "
      "torch: %s) instances=%zu\n",
      i, messaging::ToString(reply.status), ms, torch_ms, p.total_ms, ms - p.total_ms,
      reply.timing.queue_ms, reply.timing.frame_ms, reply.timing.encode_ms, reply.timing.service_ms,
      p.preprocess_ms, p.trunk_ms, p.proposals_ms, p.grasp_head_ms, p.instance_ms, p.checks_ms,
      torch_stages.c_str(), reply.candidates.size());
  std::fflush(stdout);
}

/// Steps 3 and 4: end to end and the PyTorch forward, in turn on each frame: whatever else the
/// machine does at the time slows both sides alike (one side after the other drifted by 30 %).
Samples Measure(const BenchOptions& options, const BenchFrames& frames, TorchForward& torch) {
  const std::optional<dds::ParticipantSecurity> security =
      options.dds_security ? std::optional(dds::ParticipantSecurity::FromFolder(
                                 options.site / "participants" / "bench"))
                           : std::nullopt;
  const dds::Participant participant(options.domain, security ? &*security : nullptr);
  messaging::DetectClient client(participant);
  // the dds source only: an operator's identity (--dds-security) may not publish frames
  std::optional<messaging::CameraPublisher> camera;
  if (!options.inline_frames) camera.emplace(participant);
  if (!client.WaitForService(60s) || (camera && !camera->WaitForSubscribers(1, 60s))) {
    throw std::runtime_error("graspd did not match within 60 s");
  }
  // The reply and the client-side time, with the frame at graspd before the clock starts (dds
  // source) or in the request (inline).
  // Each frame is stamped with the wall clock (graspd refuses frames whose stamp is far from its
  // own, frames.max_stamp_skew_s), one stamp per send, so the reply's stamp names the frame.
  double last_stamp = 0.0;
  const auto detect =
      [&](detection::RgbdFrame frame) -> std::optional<std::pair<messaging::DetectReply, double>> {
    messaging::DetectRequest request;
    for (int attempt = 0; attempt < 5; ++attempt) {
      const double stamp = std::max(service::WallClockSeconds(), last_stamp + 1e-3);
      last_stamp = stamp;
      frame.stamp_s = stamp;
      if (options.inline_frames) {
        request.frame = frame;
      } else {
        camera->Publish(frame);
        std::this_thread::sleep_for(150ms);  // the frame reaches graspd before the request
      }
      const auto t0 = Clock::now();
      messaging::DetectReply reply = client.Detect(request, 120s);
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      if (reply.frame_stamp_s == stamp) return std::make_pair(std::move(reply), ms);
    }
    return std::nullopt;
  };
  for (int warm = 0; warm < 2; ++warm) {
    if (const auto result = detect(frames.rgbd[0])) {
      torch.MsOn(frames, 0, result->first.candidates.size());
    }
  }
  Samples samples;
  const auto idle = std::chrono::duration<double>(options.idle_s);
  for (std::size_t i = 0; i < frames.rgbd.size(); ++i) {
    std::this_thread::sleep_for(idle);
    const auto result = detect(frames.rgbd[i]);
    if (!result) {
      std::fprintf(stderr, "detect-bench: frame %zu: graspd never detected on it\n", i);
      continue;
    }
    const auto& [reply, ms] = *result;
    samples.e2e_ms.push_back(ms);
    samples.overhead_ms.push_back(ms - reply.timing.pipeline.total_ms);
    samples.in_graspd_ms.push_back(reply.timing.service_ms - reply.timing.pipeline.total_ms);
    samples.wire_ms.push_back(ms - reply.timing.service_ms);
    samples.instances.push_back(static_cast<double>(reply.candidates.size()));
    samples.torch_ms.push_back(torch.MsOn(frames, i, reply.candidates.size()));
    PrintFrame(i, reply, ms, samples.torch_ms.back(), torch.stages());
  }
  return samples;
}

/// A throwaway DDS Security site in `dir` with participants graspd and bench (an operator).
fs::path MakeSite(const fs::path& dir) {
  fs::path site = dir / "site";
  RunPki({{"init", site.string(), "--site", "detect-bench"},
          {"enrol", site.string(), "graspd", "graspd"},
          {"enrol", site.string(), "bench", "operator"}},
         dir / "pki.log");
  return site;
}

int RunBench(BenchOptions options) {
  const fs::path model_dir = fs::absolute(options.model);
  const TempDir scratch("detect-bench");
  if (options.dds_security) {
    options.site = MakeSite(scratch.path());
    std::printf("DDS Security on: a site of its own in %s\n", options.site.c_str());
  }
  const BenchFrames frames = RenderFrames(options, scratch.path());

  Child graspd(GraspdCommand(options, model_dir), scratch.path() / "graspd.log");
  std::printf("graspd %s\n", WaitForGraspdReady(graspd, scratch.path() / "graspd.log").c_str());
  TorchForward torch(model_dir, options.threads, options.refine_masks,
                     scratch.path() / "torch_forward.log");
  const Samples samples = Measure(options, frames, torch);
  graspd.Signal(SIGTERM);
  graspd.Wait();
  const double torch_p50 = Percentile(samples.torch_ms, 50);
  std::printf("torch_forward: p50_ms=%s p95_ms=%s frames=%zu threads=%d\n",
              Figure(torch_p50).c_str(), Figure(Percentile(samples.torch_ms, 95)).c_str(),
              samples.torch_ms.size(), options.threads);

  // 5. Cyclone's own round trip on loopback, back to back and at 5 Hz.
  const double rtt_ms = DdsperfRttMs(options.domain + 1, "", scratch.path());
  const double idle_rtt_ms = DdsperfRttMs(options.domain + 1, "5Hz", scratch.path());

  const double e2e_p50 = Percentile(samples.e2e_ms, 50);
  std::printf(
      "detect-bench: e2e_p50_ms=%s e2e_p95_ms=%s torch_forward_p50_ms=%s ratio=%s "
      "dds_overhead_p50_ms=%s dds_in_graspd_p50_ms=%s dds_wire_p50_ms=%s ddsperf_rtt_p50_ms=%s "
      "ddsperf_rtt_5hz_p50_ms=%s instances=%s idle_s=%s\n",
      Figure(e2e_p50).c_str(), Figure(Percentile(samples.e2e_ms, 95)).c_str(),
      Figure(torch_p50).c_str(), Figure(e2e_p50 / torch_p50, 2).c_str(),
      Figure(Percentile(samples.overhead_ms, 50), 2).c_str(),
      Figure(Percentile(samples.in_graspd_ms, 50), 3).c_str(),
      Figure(Percentile(samples.wire_ms, 50), 3).c_str(), Figure(rtt_ms, 3).c_str(),
      Figure(idle_rtt_ms, 3).c_str(), Figure(Percentile(samples.instances, 50), 0).c_str(),
      Figure(options.idle_s, 1).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"detect-bench: graspd over loopback DDS against the PyTorch forward"};
  BenchOptions options;
  app.add_option("--model", options.model,
                 "model directory (manifest.json, three graphs, model.pt)")
      ->required();
  app.add_option("--frames", options.frames, "frames to time")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--threads", options.threads, "threads of OpenCV in graspd and of torch")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--convolution", options.convolution,
                 "graspd's convolution auto|opencv|fast (default: graspd.yaml's)")
      ->check(CLI::IsMember({"auto", "opencv", "fast"}));
  app.add_flag("--refine-masks", options.refine_masks,
               "graspd refines the masks with the model's refiner, and the PyTorch reference "
               "times the refiner too (the default, as graspd.yaml ships it)");
  app.add_flag_callback(
      "--coarse-masks", [&options] { options.refine_masks = false; },
      "graspd and the PyTorch reference keep the instance head's coarse masks");
  app.add_flag("--inline", options.inline_frames,
               "send the frames in the requests (default: camera/rgbd)");
  app.add_option("--idle-s", options.idle_s, "seconds graspd idles before each timed request")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  app.add_option("--graspd", options.graspd, "the graspd to start")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--domain", options.domain, "DDS domain (ddsperf uses the next one)")
      ->check(CLI::Range(0, 231))
      ->capture_default_str();
  app.add_option("--seed", options.seed, "crane-sim seed of the scenes")->capture_default_str();
  app.add_flag("--dds-security", options.dds_security,
               "graspd and the bench under DDS Security (a site of their own; needs --inline)");
  CLI11_PARSE(app, argc, argv);
  if (options.dds_security && !options.inline_frames) {
    std::fprintf(stderr, "detect-bench: --dds-security needs --inline (docs/security.md)\n");
    return 2;
  }

  if (std::getenv("CYCLONEDDS_URI") == nullptr) {
    std::fprintf(stderr,
                 "detect-bench: set CYCLONEDDS_URI (e.g. %s)"
                 " so that the benchmark's DDS traffic stays on loopback\n",
                 cranepick::build_tree::LoopbackDdsUri().c_str());
    return 2;
  }
  try {
    return RunBench(options);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "detect-bench: %s\n", error.what());
    return 1;
  }
}
