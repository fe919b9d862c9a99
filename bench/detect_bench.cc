// detect-bench: the detection service end to end against the bare PyTorch forward of the same
// model on the same frames, in one run. Prints figures; never passes or
// fails on them.
//
//   detect-bench --model DIR [--frames N] [--threads T] [--convolution C] [--inline] [--domain D]
//                [--seed S]
//
// 1. Renders N crane-sim scenes (5…10 logs, 640x480) into a scratch directory.
// 2. Starts graspd (--model DIR, --threads T, and --convolution C where given) over loopback DDS
//    in domain D, and prints graspd's ready line (it names the convolution); with the default dds
//    frame source each frame is published on camera/rgbd before its request, as the camera does;
//    with --inline it travels in the request.
// 3. e2e: request written to reply taken, measured by the client (DetectClient::Detect), after two
//    untimed warm-up requests; dds_overhead = e2e − the pipeline time graspd reports for that
//    request (reply timing.pipeline_ms); instances = instance masks computed per frame.
// 4. torch_forward: bench/torch_forward.py --serve in /usr/bin/python3 (started with graspd, the
//    model loaded once), T torch threads, the same number of instance-head runs per frame; each
//    frame goes to graspd and then to PyTorch before the next, so that both sides see the
//    machine in the same state. ratio = e2e p50 / torch_forward p50.
// 5. ddsperf_rtt: `ddsperf ping`/`pong` round trip on loopback in domain D + 1 (3 s).
//
// Ends with:
// detect-bench: e2e_p50_ms=T e2e_p95_ms=T torch_forward_p50_ms=T ratio=R dds_overhead_p50_ms=T
// ddsperf_rtt_p50_ms=T instances=K   (one line; "nan" for a figure that could not be measured)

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

#include "common/process.h"
#include "messaging/camera_topic.h"
#include "messaging/detect_client.h"
#include "service/frame_source.h"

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
  /// The exit code, -1 after a signal.
  int Wait() {
    child_.Wait();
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

/// The p50 round trip from `ddsperf ping` against a `ddsperf pong` in domain `domain`, ms.
double DdsperfRttMs(std::uint32_t domain, const fs::path& scratch) {
  const std::string id = std::to_string(domain);
  Child pong({"ddsperf", "-i", id, "-D", "6", "pong", "waitset"}, scratch / "ddsperf-pong.log");
  std::this_thread::sleep_for(300ms);
  const auto [code, output] =
      Run({"ddsperf", "-i", id, "-D", "4", "ping", "waitset"}, scratch / "ddsperf-ping.log");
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"detect-bench: graspd over loopback DDS against the PyTorch forward"};
  std::string model;
  int frames = 20;
  int threads = 1;
  bool inline_frames = false;
  std::string convolution;
  std::uint32_t domain = 225;
  std::uint64_t seed = 2024;
  app.add_option("--model", model, "model directory (manifest.json, three graphs, model.pt)")
      ->required();
  app.add_option("--frames", frames, "frames to time")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--threads", threads, "threads of OpenCV in graspd and of torch")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--convolution", convolution,
                 "graspd's convolution auto|opencv|fast (default: graspd.yaml's)")
      ->check(CLI::IsMember({"auto", "opencv", "fast"}));
  app.add_flag("--inline", inline_frames, "send the frames in the requests (default: camera/rgbd)");
  app.add_option("--domain", domain, "DDS domain (ddsperf uses the next one)")
      ->check(CLI::Range(0, 231))
      ->capture_default_str();
  app.add_option("--seed", seed, "crane-sim seed of the scenes")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  if (std::getenv("CYCLONEDDS_URI") == nullptr) {
    std::fprintf(stderr,
                 "detect-bench: set CYCLONEDDS_URI (e.g. file://%s/deploy/cyclonedds/loopback.xml)"
                 " so that the benchmark's DDS traffic stays on loopback\n",
                 CRANEPICK_SOURCE_DIR);
    return 2;
  }
  const fs::path model_dir = fs::absolute(model);
  const fs::path bin = CRANEPICK_BIN_DIR;
  const fs::path source = CRANEPICK_SOURCE_DIR;
  std::string pattern = (fs::temp_directory_path() / "detect-bench-XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror("detect-bench: mkdtemp");
    return 1;
  }
  const fs::path scratch = pattern;
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ignored;
      fs::remove_all(dir, ignored);
    }
  } cleanup{scratch};

  // 1. Frames.
  const fs::path dataset = scratch / "frames";
  const auto [render_code, render_output] =
      Run({(bin / "crane-sim").string(), "dataset", "--out", dataset.string(), "--scenes",
           std::to_string(frames), "--seed", std::to_string(seed), "--min-logs", "5", "--max-logs",
           "10", "--camera", (source / "deploy/config/camera.yaml").string(), "--sequencer",
           (source / "deploy/config/sequencer.yaml").string(), "--threads", "1"},
          scratch / "crane-sim.log");
  if (render_code != 0) {
    std::fprintf(stderr, "detect-bench: crane-sim dataset failed:\n%s\n", render_output.c_str());
    return 1;
  }
  std::vector<fs::path> names;
  for (const fs::directory_entry& e : fs::directory_iterator(dataset / "rgb")) {
    names.push_back(e.path().filename());
  }
  std::sort(names.begin(), names.end());
  std::vector<detection::RgbdFrame> rgbd;
  for (const fs::path& name : names) {
    fs::path scene = dataset / "scenes" / name;
    scene.replace_extension(".json");
    rgbd.push_back(service::ReadFramePair(dataset / "rgb" / name, dataset / "depth" / name, scene,
                                          dataset / "camera.yaml"));
  }

  // 2. graspd.
  std::vector<std::string> graspd_command = {(bin / "graspd").string(),
                                             "--config",
                                             (source / "deploy/config/graspd.yaml").string(),
                                             "--domain",
                                             std::to_string(domain),
                                             "--model",
                                             model_dir.string(),
                                             "--source",
                                             inline_frames ? "inline" : "dds",
                                             "--threads",
                                             std::to_string(threads)};
  if (!convolution.empty()) {
    graspd_command.insert(graspd_command.end(), {"--convolution", convolution});
  }
  Child graspd(graspd_command, scratch / "graspd.log");
  const auto start = Clock::now();
  while (ReadText(scratch / "graspd.log").find("ready:") == std::string::npos) {
    if (!graspd.Running() || Clock::now() - start > 120s) {
      std::fprintf(stderr, "detect-bench: graspd did not start:\n%s\n",
                   ReadText(scratch / "graspd.log").c_str());
      return 1;
    }
    std::this_thread::sleep_for(20ms);
  }
  {
    const std::string log = ReadText(scratch / "graspd.log");
    const std::size_t at = log.find("ready:");
    std::printf("graspd %s\n", log.substr(at, log.find('\n', at) - at).c_str());
  }

  // The PyTorch side: bench/torch_forward.py --serve, loaded once, asked frame by frame.
  LineChild torch_forward(
      {"/usr/bin/python3", (source / "bench/torch_forward.py").string(), "--model",
       model_dir.string(), "--serve", "--threads", std::to_string(threads)},
      scratch / "torch_forward.log");
  // Returns the forward's time on one frame (the first `instances` grasps' masks), ms; its
  // stages in `stages`.
  std::string stages;
  const auto torch_ms_on = [&](std::size_t i, std::size_t instances) -> double {
    const auto answer = torch_forward.Ask((dataset / "rgb" / names[i]).string() + " " +
                                          (dataset / "depth" / names[i]).string() + " " +
                                          std::to_string(instances));
    std::smatch match;
    if (!answer || !std::regex_search(*answer, match, std::regex(R"(forward_ms=([0-9.]+))"))) {
      std::fprintf(stderr, "detect-bench: torch_forward.py failed on frame %zu: %s\n%s\n", i,
                   answer ? answer->c_str() : "(ended)",
                   ReadText(scratch / "torch_forward.log").c_str());
      return kNan;
    }
    stages = std::regex_replace(*answer, std::regex(R"(^forward_ms=[0-9.]+ | instances=.*$)"), "");
    return std::stod(match[1]);
  };

  // 3.-4. End to end and the PyTorch forward, in turn on each frame: whatever else the machine
  // does at the time slows both sides alike (one side after the other drifted by 30 %).
  std::vector<double> e2e_ms;
  std::vector<double> torch_ms;
  std::vector<double> overhead_ms;
  std::vector<double> instances;
  {
    const dds::Participant participant(domain);
    messaging::DetectClient client(participant);
    const messaging::CameraPublisher camera(participant);
    if (!client.WaitForService(60s) || (!inline_frames && !camera.WaitForSubscribers(1, 60s))) {
      std::fprintf(stderr, "detect-bench: graspd did not match within 60 s\n");
      return 1;
    }
    // Returns the reply and the client-side time, with the frame at graspd before the clock
    // starts (dds source) or in the request (inline).
    const auto detect =
        [&](detection::RgbdFrame frame,
            double stamp) -> std::optional<std::pair<messaging::DetectReply, double>> {
      frame.stamp_s = stamp;
      messaging::DetectRequest request;
      for (int attempt = 0; attempt < 5; ++attempt) {
        if (inline_frames) {
          request.frame = frame;
        } else {
          camera.Publish(frame);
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
      if (const auto result = detect(rgbd[0], -1.0 - warm)) {
        torch_ms_on(0, result->first.candidates.size());
      }
    }
    for (std::size_t i = 0; i < rgbd.size(); ++i) {
      const auto result = detect(rgbd[i], 1.0 + static_cast<double>(i));
      if (!result) {
        std::fprintf(stderr, "detect-bench: frame %zu: graspd never detected on it\n", i);
        continue;
      }
      const auto& [reply, ms] = *result;
      const double overhead = ms - reply.timing.pipeline.total_ms;
      const detection::Timing& p = reply.timing.pipeline;
      e2e_ms.push_back(ms);
      overhead_ms.push_back(overhead);
      instances.push_back(static_cast<double>(reply.candidates.size()));
      torch_ms.push_back(torch_ms_on(i, reply.candidates.size()));
      std::printf(
          "frame %zu: %s e2e_ms=%.1f torch_forward_ms=%.1f pipeline_ms=%.1f dds_overhead_ms=%.2f "
          "(in graspd: queue_ms=%.2f frame_ms=%.2f encode_ms=%.2f service_ms=%.1f; pipeline: "
          "preprocess_ms=%.1f "
          "trunk_ms=%.1f proposals_ms=%.1f grasp_head_ms=%.1f instance_ms=%.1f checks_ms=%.1f; "
          "torch: %s) instances=%zu\n",
          i, messaging::ToString(reply.status), ms, torch_ms.back(), reply.timing.pipeline.total_ms,
          overhead, reply.timing.queue_ms, reply.timing.frame_ms, reply.timing.encode_ms,
          reply.timing.service_ms, p.preprocess_ms, p.trunk_ms, p.proposals_ms, p.grasp_head_ms,
          p.instance_ms, p.checks_ms, stages.c_str(), reply.candidates.size());
      std::fflush(stdout);
    }
  }
  graspd.Signal(SIGTERM);
  graspd.Wait();
  const double torch_p50 = Percentile(torch_ms, 50);
  std::printf("torch_forward: p50_ms=%s p95_ms=%s frames=%zu threads=%d\n",
              Figure(torch_p50).c_str(), Figure(Percentile(torch_ms, 95)).c_str(), torch_ms.size(),
              threads);

  // 5. Cyclone's own round trip on loopback.
  const double rtt_ms = DdsperfRttMs(domain + 1, scratch);

  const double e2e_p50 = Percentile(e2e_ms, 50);
  std::printf(
      "detect-bench: e2e_p50_ms=%s e2e_p95_ms=%s torch_forward_p50_ms=%s ratio=%s "
      "dds_overhead_p50_ms=%s ddsperf_rtt_p50_ms=%s instances=%s\n",
      Figure(e2e_p50).c_str(), Figure(Percentile(e2e_ms, 95)).c_str(), Figure(torch_p50).c_str(),
      Figure(e2e_p50 / torch_p50, 2).c_str(), Figure(Percentile(overhead_ms, 50), 2).c_str(),
      Figure(rtt_ms, 3).c_str(), Figure(Percentile(instances, 50), 0).c_str());
  return 0;
}
