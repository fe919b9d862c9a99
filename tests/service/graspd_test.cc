// graspd and graspctl as real processes over loopback DDS, with the shipped model: detection on
// the files, dds and inline frame sources, concurrent clients, a killed and restarted graspd, bad
// requests, SIGTERM, and the systemd notifications.

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <regex>
#include <set>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "idl/topics.h"
#include "messaging/camera_topic.h"
#include "messaging/detect_client.h"
#include "service/frame_source.h"
#include "tests/messaging/messaging_test_support.h"
#include "tests/service/graspd_test_support.h"

namespace cranepick::service {
namespace {

using ::testing::HasSubstr;
using namespace testing;
using namespace messaging::testing;  // the DDS domains of every test, in one list
using cranepick::testing::BinDir;
using cranepick::testing::WaitFor;

void ExpectPlausibleOkReply(const messaging::DetectReply& reply) {
  EXPECT_EQ(reply.status, messaging::DetectStatus::kOk) << reply.message;
  EXPECT_EQ(reply.model_id, "default");
  ASSERT_FALSE(reply.candidates.empty());
  for (std::size_t i = 1; i < reply.candidates.size(); ++i) {
    EXPECT_GE(reply.candidates[i - 1].score, reply.candidates[i].score) << "sorted by score";
  }
  const detection::Candidate* best = reply.BestPassed();
  ASSERT_NE(best, nullptr);
  // A log of the pile: inside the camera's view of the cell, on or above the floor.
  EXPECT_GT(best->p_WG.x(), 0.4);
  EXPECT_LT(best->p_WG.x(), 2.0);
  EXPECT_GT(best->p_WG.z(), -0.02);
  EXPECT_LT(best->p_WG.z(), 0.5);
  EXPECT_GT(best->diameter_m, 0.0);
  EXPECT_GT(best->opening_m, 0.0);
}

TEST(Graspd, GraspctlDetectsOnTheFilesSourceAndPings) {
  TempDir dir;
  // A pile where the shipped checks pass some candidate (5 of 16), so that the reply is OK. The
  // pile of seed 2 served until check 5 compared the ring with the log's top along its axis
  // (2026-12-24): now all 22 of its candidates fail, a NO_GRASP reply this test does not test.
  RenderScene(dir / "scene", 9);
  GraspdProcess graspd(kDomainGraspctlFiles,
                       {"--source", "files", "--frames-dir", (dir / "scene").string()},
                       dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const std::string domain = std::to_string(kDomainGraspctlFiles);

  const ProcessResult ping =
      RunProcess(BinDir() / "graspctl", {"ping", "--domain", domain}, dir / "ping.log");
  EXPECT_EQ(ping.exit_code, 0) << ping.output;
  EXPECT_THAT(ping.output, HasSubstr("graspd: serving"));
  EXPECT_THAT(ping.output, HasSubstr("source=files"));

  const fs::path overlay = dir / "overlay.png";
  const ProcessResult detect =
      RunProcess(BinDir() / "graspctl",
                 {"detect", "--json", "--domain", domain, "--timeout-ms", "120000", "--overlay",
                  overlay.string(), "--image", (dir / "scene" / "rgb.png").string()},
                 dir / "detect.log");
  ASSERT_EQ(detect.exit_code, 0) << detect.output << graspd.Log();
  const std::string json_text = detect.output.substr(0, detect.output.rfind("graspctl: overlay"));
  EXPECT_THAT(detect.output, HasSubstr("graspctl: overlay " + overlay.string()));
  const nlohmann::json reply = nlohmann::json::parse(json_text);
  EXPECT_EQ(reply.at("status"), "OK");
  EXPECT_EQ(reply.at("model_id"), "default");
  EXPECT_EQ(reply.at("frame_id"), "zed-ceiling");
  EXPECT_GE(reply.at("candidates").size(), 1u);
  EXPECT_GT(reply.at("timing_ms").at("pipeline").get<double>(), 0.0);
  EXPECT_FALSE(reply.at("candidates")[0].at("mask").is_null()) << "--overlay asks for masks";
  const cv::Mat picture = cv::imread(overlay.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(picture.empty());
  EXPECT_EQ(picture.cols, 640);
  EXPECT_EQ(picture.rows, 480);
  const cv::Mat rgb = cv::imread((dir / "scene" / "rgb.png").string(), cv::IMREAD_COLOR);
  EXPECT_GT(cv::norm(picture, rgb, cv::NORM_L1), 0.0) << "something drawn";

  const ProcessResult text =
      RunProcess(BinDir() / "graspctl", {"detect", "--domain", domain, "--timeout-ms", "120000"},
                 dir / "text.log");
  EXPECT_EQ(text.exit_code, 0) << text.output;
  EXPECT_THAT(text.output, HasSubstr("OK: "));
  EXPECT_THAT(text.output, HasSubstr("p_WG_m"));
}

TEST(Graspd, GraspctlSendsItsFrameInline) {
  TempDir dir;
  RenderScene(dir / "scene", 4);
  GraspdProcess graspd(kDomainGraspctlInline, {"--source", "inline"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const ProcessResult detect =
      RunProcess(BinDir() / "graspctl",
                 {"detect", "--json", "--domain", std::to_string(kDomainGraspctlInline),
                  "--timeout-ms", "120000", "--rgb", (dir / "scene" / "rgb.png").string(),
                  "--depth", (dir / "scene" / "depth.png").string(), "--max-candidates", "3"},
                 dir / "detect.log");
  ASSERT_EQ(detect.exit_code, 0) << detect.output << graspd.Log();
  const nlohmann::json reply = nlohmann::json::parse(detect.output);
  EXPECT_EQ(reply.at("status"), "OK");
  int passed = 0;
  for (const nlohmann::json& c : reply.at("candidates")) passed += c.at("passed").get<bool>();
  EXPECT_GE(passed, 1);
  EXPECT_LE(passed, 3) << "--max-candidates 3 that pass";

  // Without a frame, the inline source has nothing to detect on: ERROR, exit status 3.
  const ProcessResult no_frame = RunProcess(
      BinDir() / "graspctl",
      {"detect", "--domain", std::to_string(kDomainGraspctlInline), "--timeout-ms", "120000"},
      dir / "no_frame.log");
  EXPECT_EQ(no_frame.exit_code, 3) << no_frame.output;
  EXPECT_THAT(no_frame.output, HasSubstr("ERROR: graspd runs with frame source 'inline'"));
}

TEST(Graspd, EightConcurrentClientsEachGetTheirOwnReplies) {
  TempDir dir;
  RenderScene(dir / "scene", 5);
  const detection::RgbdFrame frame = SceneFrame(dir / "scene");
  GraspdProcess graspd(kDomainConcurrent, {"--source", "inline"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();

  constexpr int kClients = 8;
  constexpr int kRequestsEach = 2;
  struct Outcome {
    std::vector<double> sent_stamps;
    std::vector<double> reply_stamps;
    std::vector<std::int64_t> reply_seqs;
    std::uint64_t guid = 0;
    std::string error;
  };
  std::vector<Outcome> outcomes(kClients);
  std::atomic<int> ready{0};
  std::vector<std::thread> clients;
  clients.reserve(kClients);
  for (int i = 0; i < kClients; ++i) {
    clients.emplace_back([&, i] {
      Outcome& out = outcomes[static_cast<std::size_t>(i)];
      try {
        // Each client has its own participant, as separate processes would.
        const dds::Participant participant(kDomainConcurrent);
        messaging::DetectClient client(participant);
        out.guid = client.guid();
        if (!client.WaitForService(60s)) throw std::runtime_error("no service");
        ++ready;
        WaitFor([&] { return ready.load() == kClients; }, 60s);  // start together
        for (int k = 0; k < kRequestsEach; ++k) {
          messaging::DetectRequest request;
          request.frame = frame;
          request.frame->stamp_s = 1000.0 * (i + 1) + k;  // graspd echoes the frame's stamp
          request.max_candidates = 1 + (i % 3);
          out.sent_stamps.push_back(request.frame->stamp_s);
          const messaging::DetectReply reply = client.Detect(request, 300s);
          EXPECT_EQ(reply.guid, client.guid());
          EXPECT_EQ(reply.status, messaging::DetectStatus::kOk) << reply.message;
          EXPECT_LE(std::count_if(reply.candidates.begin(), reply.candidates.end(),
                                  [](const detection::Candidate& c) { return c.passed; }),
                    1 + (i % 3));
          out.reply_stamps.push_back(reply.frame_stamp_s);
          out.reply_seqs.push_back(reply.seq);
        }
      } catch (const std::exception& e) {
        out.error = e.what();
      }
    });
  }
  for (std::thread& t : clients) t.join();
  std::set<std::uint64_t> guids;
  for (int i = 0; i < kClients; ++i) {
    const Outcome& out = outcomes[static_cast<std::size_t>(i)];
    SCOPED_TRACE("client " + std::to_string(i));
    EXPECT_EQ(out.error, "");
    EXPECT_EQ(out.reply_stamps, out.sent_stamps) << "each reply is about the client's own frame";
    EXPECT_EQ(out.reply_seqs, (std::vector<std::int64_t>{1, 2}));
    guids.insert(out.guid);
  }
  EXPECT_EQ(guids.size(), static_cast<std::size_t>(kClients)) << "distinct client guids";
  EXPECT_TRUE(graspd.process().Running());
  // graspd logs a request's line after sending its reply: the last line may come a moment after
  // the last reply (seen once in make test on a loaded machine: 15 of 16 when read at once).
  const auto ok_lines = [&graspd] {
    const std::string log = graspd.Log();
    std::size_t lines = 0;
    for (std::size_t at = log.find(": OK,"); at != std::string::npos;
         at = log.find(": OK,", at + 1)) {
      ++lines;
    }
    return lines;
  };
  const std::size_t expected = static_cast<std::size_t>(kClients) * kRequestsEach;
  WaitFor([&] { return ok_lines() >= expected; }, 10s);
  EXPECT_EQ(ok_lines(), expected) << graspd.Log();
}

TEST(Graspd, KilledGraspdTimesOutTheClientWhichSucceedsAfterRestart) {
  TempDir dir;
  RenderScene(dir / "scene", 6);
  const std::vector<std::string> args = {"--source", "files", "--frames-dir",
                                         (dir / "scene").string()};
  const dds::Participant participant(kDomainRestart);
  messaging::DetectClient client(participant);
  {
    GraspdProcess graspd(kDomainRestart, args, dir / "graspd1.log");
    ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
    const messaging::DetectReply reply = client.Detect(messaging::DetectRequest{}, 120s);
    EXPECT_EQ(reply.status, messaging::DetectStatus::kOk) << reply.message;
    graspd.process().Signal(SIGKILL);
    EXPECT_EQ(graspd.WaitExit(), -1);
  }
  // The long-lived client still has graspd's endpoints matched until their lease runs out: it
  // sends, and no reply comes.
  try {
    client.Detect(messaging::DetectRequest{}, 3s);
    ADD_FAILURE() << "a reply from a killed graspd";
  } catch (const messaging::DetectTimeout& e) {
    EXPECT_THAT(e.what(), ::testing::AnyOf(HasSubstr("no reply from graspd to request seq 2"),
                                           HasSubstr("no graspd in DDS domain")));
    EXPECT_THAT(e.what(), HasSubstr("within 3000 ms"));
  }
  // A fresh graspctl finds nobody at all.
  const std::string domain = std::to_string(kDomainRestart);
  const ProcessResult lonely =
      RunProcess(BinDir() / "graspctl", {"detect", "--domain", domain, "--timeout-ms", "2000"},
                 dir / "lonely.log");
  EXPECT_EQ(lonely.exit_code, 4) << lonely.output;
  EXPECT_THAT(lonely.output, HasSubstr("no graspd in DDS domain " + domain + " within 2000 ms"));

  GraspdProcess graspd(kDomainRestart, args, dir / "graspd2.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const ProcessResult ping =
      RunProcess(BinDir() / "graspctl", {"ping", "--domain", domain, "--timeout-ms", "30000"},
                 dir / "ping.log");
  ASSERT_EQ(ping.exit_code, 0) << ping.output;
  // The restarted graspd answers the same client. Its first request can still be lost when it
  // was written before the new graspd's reader had matched (volatile service topics, as in ROS
  // 2), so the client retries as the sequencer does, a bounded number of times.
  std::optional<messaging::DetectReply> reply;
  for (int attempt = 0; attempt < 3 && !reply; ++attempt) {
    try {
      reply = client.Detect(messaging::DetectRequest{}, 60s);
    } catch (const messaging::DetectTimeout& e) {
      ADD_FAILURE() << "attempt " << attempt << ": " << e.what();
    }
  }
  ASSERT_TRUE(reply.has_value());
  EXPECT_EQ(reply->status, messaging::DetectStatus::kOk) << reply->message;
  const ProcessResult detect =
      RunProcess(BinDir() / "graspctl", {"detect", "--domain", domain, "--timeout-ms", "120000"},
                 dir / "detect.log");
  EXPECT_EQ(detect.exit_code, 0) << detect.output;
}

TEST(Graspd, BadRequestsGetErrorRepliesAndGraspdKeepsServing) {
  TempDir dir;
  RenderScene(dir / "scene", 7);
  const detection::RgbdFrame frame = SceneFrame(dir / "scene");
  GraspdProcess graspd(kDomainBadRequests, {"--source", "inline"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const dds::Participant participant(kDomainBadRequests);
  RawRequester raw(participant);
  messaging::DetectRequest good;
  good.frame = frame;
  const messaging::EncodedRequest encoded(good);
  std::int64_t seq = 0;
  const auto ask = [&](Request sample) {
    std::optional<messaging::DetectReply> reply = raw.Ask(sample, 77, ++seq);
    if (!reply) throw std::runtime_error("no reply to seq " + std::to_string(seq));
    return *reply;
  };

  Request sample = encoded.sample();
  sample.frame.colour_encoding = const_cast<char*>("rgb8");
  messaging::DetectReply reply = ask(sample);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("bad frame: camera frame: colour_encoding 'rgb8'"));
  EXPECT_EQ(reply.guid, 77u);
  EXPECT_EQ(reply.seq, seq);

  sample = encoded.sample();
  sample.frame.intrinsics.width = 320;
  reply = ask(sample);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("320x480 bgr8 needs"));

  sample = encoded.sample();
  sample.max_candidates = 0;
  reply = ask(sample);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("bad request: request: max_candidates 0"));

  // Decodes, but the pipeline refuses it: no valid depth at all.
  messaging::DetectRequest no_depth = good;
  no_depth.frame->depth.setTo(std::numeric_limits<float>::quiet_NaN());
  reply = ask(messaging::EncodedRequest(no_depth).sample());
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("bad frame: "));

  // A flat empty floor: a fine frame without a log.
  messaging::DetectRequest empty = good;
  empty.frame->bgr.setTo(cv::Scalar(128, 128, 128));
  empty.frame->depth.setTo(1.7f);
  reply = ask(messaging::EncodedRequest(empty).sample());
  EXPECT_EQ(reply.status, messaging::DetectStatus::kNoGrasp) << reply.message;

  reply = ask(encoded.sample());
  ExpectPlausibleOkReply(reply);
  EXPECT_TRUE(graspd.process().Running());
}

TEST(Graspd, DdsFrameSourceUsesTheNewestCameraFrame) {
  TempDir dir;
  RenderScene(dir / "scene", 8);
  detection::RgbdFrame frame = SceneFrame(dir / "scene");
  GraspdProcess graspd(kDomainDdsSource, {"--source", "dds"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const dds::Participant participant(kDomainDdsSource);
  messaging::DetectClient client(participant);

  // No camera yet: graspd waits frames.wait_s for one, then says so.
  messaging::DetectReply reply = client.Detect(messaging::DetectRequest{}, 120s);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("no camera frame on camera/rgbd"));

  const messaging::CameraPublisher camera(participant);
  ASSERT_TRUE(camera.WaitForSubscribers(1, 30s));
  std::atomic<bool> stop{false};
  std::atomic<int> published{0};
  // Stamped by the wall clock, as a camera does (graspd refuses stamps far from its own clock).
  const double first_stamp = WallClockSeconds();
  std::thread publisher([&] {
    detection::RgbdFrame f = frame;
    while (!stop) {
      f.stamp_s = first_stamp + 0.001 * published.load();
      camera.Publish(f);
      ++published;
      std::this_thread::sleep_for(100ms);
    }
  });
  reply = client.Detect(messaging::DetectRequest{}, 120s);
  stop = true;
  publisher.join();
  ExpectPlausibleOkReply(reply);
  EXPECT_GE(reply.frame_stamp_s, first_stamp);
  EXPECT_LT(reply.frame_stamp_s, first_stamp + 0.001 * published.load());
  EXPECT_EQ(reply.frame_id, "zed-ceiling");
}

TEST(Graspd, SigtermStopsCleanlyWithExitCodeZero) {
  TempDir dir;
  GraspdProcess graspd(kDomainSigterm, {"--source", "inline"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  graspd.process().Signal(SIGTERM);
  EXPECT_EQ(graspd.WaitExit(), 0) << graspd.Log();
  EXPECT_THAT(graspd.Log(), HasSubstr("SIGTERM: stopping"));
  EXPECT_THAT(graspd.Log(), HasSubstr("stopped after 0 replies"));
}

TEST(Graspd, NotifiesSystemdReadyWatchdogAndStopping) {
  TempDir dir;
  NotifySocket notify(dir / "notify.sock");
  // The child inherits the environment: set it for graspd only, and take it back at once.
  setenv("NOTIFY_SOCKET", (dir / "notify.sock").c_str(), 1);
  setenv("WATCHDOG_USEC", "400000", 1);
  GraspdProcess graspd(kDomainNotify, {"--source", "inline"}, dir / "graspd.log");
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");

  ASSERT_TRUE(notify.WaitFor("READY=1", 60s)) << notify.received() << graspd.Log();
  EXPECT_THAT(notify.received(), HasSubstr("STATUS=serving: model default"));
  // READY came after DDS was up: graspd answers at once.
  const ProcessResult ping =
      RunProcess(BinDir() / "graspctl",
                 {"ping", "--domain", std::to_string(kDomainNotify), "--timeout-ms", "30000"},
                 dir / "ping.log");
  EXPECT_EQ(ping.exit_code, 0) << ping.output;
  EXPECT_TRUE(notify.WaitFor("WATCHDOG=1", 30s)) << notify.received();
  graspd.process().Signal(SIGTERM);
  EXPECT_TRUE(notify.WaitFor("STOPPING=1", 30s)) << notify.received();
  EXPECT_EQ(graspd.WaitExit(), 0) << graspd.Log();
}

TEST(Graspd, RefusesBadConfigurationAndMissingFramesNamingThem) {
  TempDir dir;
  const std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/graspd.yaml"));
  const std::string bad = std::regex_replace(text, std::regex("queue_limit: 64"), "queue_limit: 0");
  ASSERT_NE(bad, text);
  { std::ofstream(dir / "graspd.yaml") << bad; }
  const ProcessResult config = RunProcess(
      BinDir() / "graspd",
      {"--config", (dir / "graspd.yaml").string(), "--domain", std::to_string(kDomainBadConfig)},
      dir / "config.log");
  EXPECT_EQ(config.exit_code, 2) << config.output;
  EXPECT_THAT(config.output, HasSubstr("graspd.yaml: dds.queue_limit:"));

  const ProcessResult frames =
      RunProcess(BinDir() / "graspd",
                 {"--config", cranepick::testing::RepoFile("deploy/config/graspd.yaml").string(),
                  "--domain", std::to_string(kDomainBadConfig), "--source", "files", "--frames-dir",
                  (dir / "nothing-here").string()},
                 dir / "frames.log");
  EXPECT_EQ(frames.exit_code, 1) << frames.output;
  EXPECT_THAT(frames.output, HasSubstr("nothing-here: no RGB-D pair"));

  const ProcessResult model = RunProcess(
      BinDir() / "graspd",
      {"--config", cranepick::testing::RepoFile("deploy/config/graspd.yaml").string(), "--domain",
       std::to_string(kDomainBadConfig), "--model", (dir / "no-model").string()},
      dir / "model.log");
  EXPECT_EQ(model.exit_code, 1) << model.output;
  EXPECT_THAT(model.output, HasSubstr("no-model"));
}

}  // namespace
}  // namespace cranepick::service
