// graspctl: asks graspd for grasps, or whether it is there (docs/service.md).
//
//   graspctl detect [--rgb F --depth F [--camera YAML]] [--json] [--overlay out.png]
//                   [--image F] [--max-candidates K] [--timeout-ms T] [--domain N]
//                   [--dds-security DIR]
//   graspctl ping [--timeout-ms T] [--domain N] [--dds-security DIR]
//   graspctl watch [--count N] [--interval-ms I] [--timeout-ms T] [--domain N] [--dds-security DIR]
//
// detect sends the RGB-D pair given by --rgb/--depth inline, or asks for graspd's newest frame,
// and prints the reply (a table, or JSON with --json). --overlay draws the reply on the frame:
// --image, else --rgb, else the newest frame on camera/rgbd. Exit status: 0 OK, 1 NO_GRASP,
// 2 bad command line or input, 3 ERROR reply, 4 no graspd or no reply in time.
//
// ping waits until graspd's request and reply topics match and one graspd/status arrives, and
// prints it.
//
// watch is one long-lived client, as crane-sequencer is: every I ms (or at once after a reply)
// it asks graspd to detect on its newest frame and prints one line per request, `t=S seq=K
// OK|NO_GRASP|ERROR|TIMEOUT ms=M [message]`, t counted from the start; N requests (0: until
// SIGINT). It shows a link or a graspd going away and coming back, and how long discovery takes
// to recover. Exit 0 when the last request was answered, 4 otherwise.

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/install_paths.h"
#include "cranepick_idl/GraspdStatus.h"
#include "idl/topics.h"
#include "messaging/camera_topic.h"
#include "messaging/detect_client.h"
#include "service/frame_source.h"
#include "service/overlay.h"
#include "service/reply_print.h"

namespace {

namespace fs = std::filesystem;
using namespace cranepick;

constexpr int kExitOk = 0;
constexpr int kExitNoGrasp = 1;
constexpr int kExitUsage = 2;
constexpr int kExitErrorReply = 3;
constexpr int kExitTimeout = 4;

struct DetectArgs {
  std::string rgb;
  std::string depth;
  std::string camera = cranepick::DefaultConfig("camera.yaml");
  std::string image;
  std::string overlay;
  bool json = false;
  int max_candidates = 5;
};

// The DDS domain and, when --dds-security names a folder, the identity graspctl joins it with.
struct DdsLink {
  std::uint32_t domain = 0;
  std::optional<dds::ParticipantSecurity> security;

  const dds::ParticipantSecurity* identity() const { return security ? &*security : nullptr; }
};

int Detect(const DetectArgs& args, const DdsLink& link, std::chrono::milliseconds timeout) {
  const std::uint32_t domain = link.domain;
  messaging::DetectRequest request;
  request.max_candidates = args.max_candidates;
  if (args.rgb.empty() != args.depth.empty()) {
    std::fprintf(stderr, "graspctl: --rgb and --depth go together\n");
    return kExitUsage;
  }
  if (!args.rgb.empty()) {
    try {
      request.frame = service::ReadFramePair(
          args.rgb, args.depth, fs::path(args.rgb).parent_path() / "scene.json", args.camera);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "graspctl: %s\n", e.what());
      return kExitUsage;
    }
  }
  cv::Mat background;
  const std::string image = !args.image.empty() ? args.image : args.rgb;
  if (!args.overlay.empty() && !image.empty()) {
    background = cv::imread(image, cv::IMREAD_COLOR);
    if (background.empty()) {
      std::fprintf(stderr, "graspctl: %s: missing or not an image\n", image.c_str());
      return kExitUsage;
    }
  }
  request.return_masks = !args.overlay.empty();

  const dds::Participant participant(domain, link.identity());
  std::optional<messaging::CameraSubscriber> camera;
  if (!args.overlay.empty() && background.empty()) camera.emplace(participant);
  messaging::DetectClient client(participant);
  messaging::DetectReply reply;
  try {
    reply = client.Detect(request, timeout);
  } catch (const messaging::DetectTimeout& e) {
    std::fprintf(stderr, "graspctl: %s\n", e.what());
    return kExitTimeout;
  }
  if (args.json) {
    std::cout << service::ReplyJson(reply).dump(1) << "\n";
  } else {
    std::cout << service::ReplyText(reply);
  }
  std::cout.flush();  // before anything on stderr, which may share the file
  if (!args.overlay.empty()) {
    if (camera) {
      std::optional<detection::RgbdFrame> frame;
      try {
        frame = camera->WaitForFrame(timeout);
      } catch (const detection::FrameError& e) {
        std::fprintf(stderr, "graspctl: camera/rgbd: %s\n", e.what());
      }
      if (!frame) {
        std::fprintf(stderr,
                     "graspctl: no picture for --overlay: no frame on camera/rgbd (give "
                     "--image)\n");
        return kExitUsage;
      }
      background = frame->bgr;
    }
    try {
      if (!cv::imwrite(args.overlay, service::DrawDetections(background, reply))) {
        throw std::runtime_error("OpenCV cannot write it");
      }
    } catch (const std::exception& e) {
      std::fprintf(stderr, "graspctl: %s: %s\n", args.overlay.c_str(), e.what());
      return kExitUsage;
    }
    std::fprintf(stderr, "graspctl: overlay %s\n", args.overlay.c_str());
  }
  switch (reply.status) {
    case messaging::DetectStatus::kOk:
      return kExitOk;
    case messaging::DetectStatus::kNoGrasp:
      return kExitNoGrasp;
    case messaging::DetectStatus::kError:
      return kExitErrorReply;
  }
  return kExitErrorReply;
}

int Ping(const DdsLink& link, std::chrono::milliseconds timeout) {
  const std::uint32_t domain = link.domain;
  const auto start = std::chrono::steady_clock::now();
  const dds::Participant participant(domain, link.identity());
  const dds::Topic status_topic(participant, cranepick_msg_GraspdStatus_desc,
                                idl::kGraspdStatusTopic);
  const dds::Reader<cranepick_msg_GraspdStatus> status_reader(participant, status_topic,
                                                              dds::LatestOnlyQos());
  const dds::ReadCondition status_ready(status_reader);
  const dds::WaitSet waitset(participant);
  waitset.Attach(status_ready, 1);
  const messaging::DetectClient client(participant);
  if (!client.WaitForService(timeout)) {
    std::fprintf(stderr, "graspctl: no graspd in DDS domain %u within %lld ms\n", domain,
                 static_cast<long long>(timeout.count()));
    return kExitTimeout;
  }
  const auto deadline = start + timeout;
  for (;;) {
    bool printed = false;
    status_reader.TakeEach([&](const cranepick_msg_GraspdStatus& s, const dds_sample_info_t&) {
      if (printed) return;
      std::printf(
          "graspd: %s pid=%u model=%s source=%s requests=%llu errors=%llu queued=%u "
          "uptime_s=%.1f last_pipeline_ms=%.1f\n",
          s.state, s.pid, s.model_id, s.frame_source, static_cast<unsigned long long>(s.requests),
          static_cast<unsigned long long>(s.errors), s.queued, s.uptime_s, s.last_pipeline_ms);
      printed = true;
    });
    if (printed) return kExitOk;
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) break;
    waitset.Wait(left);
  }
  std::fprintf(stderr, "graspctl: graspd matched but published no graspd/status within %lld ms\n",
               static_cast<long long>(timeout.count()));
  return kExitTimeout;
}

int Watch(const DdsLink& link, int count, std::chrono::milliseconds interval,
          std::chrono::milliseconds timeout) {
  using Clock = std::chrono::steady_clock;
  const dds::Participant participant(link.domain, link.identity());
  messaging::DetectClient client(participant);
  const auto start = Clock::now();
  const auto seconds_since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  bool answered = false;
  for (int k = 1; count == 0 || k <= count; ++k) {
    const auto sent = Clock::now();
    const double t = seconds_since(start);
    std::string outcome;
    std::string message;
    try {
      const messaging::DetectReply reply = client.Detect(messaging::DetectRequest{}, timeout);
      outcome = messaging::ToString(reply.status);
      if (reply.status == messaging::DetectStatus::kError) message = " " + reply.message;
      answered = true;
    } catch (const messaging::DetectTimeout& e) {
      outcome = "TIMEOUT";
      message = std::string(" ") + e.what();
      answered = false;
    }
    std::printf("t=%.3f seq=%d %s ms=%.1f%s\n", t, k, outcome.c_str(), 1000.0 * seconds_since(sent),
                message.c_str());
    std::fflush(stdout);
    const auto next = sent + interval;
    if (Clock::now() < next) std::this_thread::sleep_for(next - Clock::now());
  }
  return answered ? kExitOk : kExitTimeout;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"graspctl: ask graspd for grasps"};
  app.require_subcommand(1);
  std::uint32_t domain = 0;
  std::string dds_security;
  int timeout_ms = 30000;
  app.add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 232));
  app.add_option("--dds-security", dds_security,
                 "DDS Security participant folder (cranepick-pki enrol; docs/security.md)");
  app.add_option("--timeout-ms", timeout_ms, "how long to wait for graspd")
      ->check(CLI::Range(1, 3600000));

  DetectArgs args;
  CLI::App* detect = app.add_subcommand("detect", "detect grasps and print the reply");
  detect->add_option("--rgb", args.rgb, "colour PNG to send inline (with --depth)");
  detect->add_option("--depth", args.depth, "16-bit depth PNG in mm to send inline");
  detect
      ->add_option("--camera", args.camera,
                   "camera.yaml for --rgb/--depth without a scene.json beside them")
      ->capture_default_str();
  detect->add_option("--image", args.image, "picture to draw --overlay on");
  detect->add_option("--overlay", args.overlay, "write the reply drawn on the frame here");
  detect->add_option("--max-candidates", args.max_candidates, "candidates to return")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  detect->add_flag("--json", args.json, "print the reply as JSON");
  int watch_count = 0;
  int interval_ms = 1000;
  CLI::App* watch = app.add_subcommand(
      "watch", "one long-lived client: a detect request every --interval-ms, one line each");
  watch->add_option("--count", watch_count, "requests (0: until stopped)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
  watch->add_option("--interval-ms", interval_ms, "from one request to the next")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  for (CLI::App* sub : {detect, app.add_subcommand("ping", "is graspd there?"), watch}) {
    sub->add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 232));
    sub->add_option("--dds-security", dds_security,
                    "DDS Security participant folder (cranepick-pki enrol; docs/security.md)");
    sub->add_option("--timeout-ms", timeout_ms, "how long to wait for graspd")
        ->check(CLI::Range(1, 3600000));
  }
  CLI11_PARSE(app, argc, argv);

  const std::chrono::milliseconds timeout(timeout_ms);
  try {
    DdsLink link{domain, std::nullopt};
    if (!dds_security.empty()) link.security = dds::ParticipantSecurity::FromFolder(dds_security);
    if (app.got_subcommand("detect")) return Detect(args, link, timeout);
    if (app.got_subcommand("watch")) {
      return Watch(link, watch_count, std::chrono::milliseconds(interval_ms), timeout);
    }
    return Ping(link, timeout);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "graspctl: %s\n", e.what());
    return kExitUsage;
  }
}
