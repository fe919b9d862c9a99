// graspd under the faults of issue 19 (docs/reliability.md), as a real process over loopback DDS
// with the shipped model: a full request queue, SIGTERM with requests queued, a frame read that
// never returns meeting a real NOTIFY_SOCKET watchdog listener, and camera frames that stop, come
// from the wrong camera or carry a stale stamp.

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <fstream>
#include <map>
#include <thread>

#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cranepick_idl/GraspdStatus.h"
#include "idl/topics.h"
#include "messaging/camera_topic.h"
#include "service/frame_source.h"
#include "tests/messaging/messaging_test_support.h"
#include "tests/service/graspd_test_support.h"

namespace cranepick::service {
namespace {

using ::testing::HasSubstr;
using namespace testing;
using namespace messaging::testing;
using cranepick::testing::WaitFor;

/// Waits until `count` replies have arrived (or `timeout` passed) and returns them in arrival
/// order.
std::vector<messaging::DetectReply> Collect(RawRequester& raw, std::size_t count,
                                            std::chrono::milliseconds timeout) {
  std::vector<messaging::DetectReply> replies;
  WaitFor(
      [&] {
        for (messaging::DetectReply& r : raw.Take()) replies.push_back(std::move(r));
        return replies.size() >= count;
      },
      timeout);
  return replies;
}

bool Detected(const messaging::DetectReply& reply) {
  return reply.status == messaging::DetectStatus::kOk ||
         reply.status == messaging::DetectStatus::kNoGrasp;
}

TEST(GraspdFaults, AFullQueueIsAnsweredBusyAtOnceAndEveryRequestGetsOneReply) {
  TempDir dir;
  RenderScene(dir / "scene", 21);
  const fs::path config =
      EditedGraspdConfig(dir / "graspd.yaml", {{"queue_limit: 64", "queue_limit: 2"}});
  GraspdProcess graspd(kDomainQueueFull, {"--source", "inline"}, dir / "graspd.log", config);
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const dds::Participant participant(kDomainQueueFull);
  RawRequester raw(participant);
  ASSERT_TRUE(raw.WaitForGraspd());
  messaging::DetectRequest request;
  request.frame = SceneFrame(dir / "scene");
  const messaging::EncodedRequest encoded(request);

  constexpr int kRequests = 12;
  for (int seq = 1; seq <= kRequests; ++seq) raw.Send(encoded.sample(), 5, seq);
  const std::vector<messaging::DetectReply> replies = Collect(raw, kRequests, 300s);
  ASSERT_EQ(replies.size(), static_cast<std::size_t>(kRequests)) << graspd.Log();

  std::map<std::int64_t, int> per_seq;
  int busy = 0;
  int detected = 0;
  for (const messaging::DetectReply& reply : replies) {
    ++per_seq[reply.seq];
    if (Detected(reply)) {
      ++detected;
    } else {
      EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
      EXPECT_THAT(reply.message,
                  HasSubstr("busy: queue full: 2 requests are waiting (dds.queue_limit)"));
      ++busy;
    }
  }
  EXPECT_EQ(per_seq.size(), static_cast<std::size_t>(kRequests)) << "one reply per request";
  for (const auto& [seq, n] : per_seq) EXPECT_EQ(n, 1) << "seq " << seq;
  // One running and two waiting while the burst arrives: most of the rest are refused (the
  // worker may finish one or two while 14 MB of frames cross loopback).
  EXPECT_GE(busy, kRequests / 2);
  EXPECT_GE(detected, 3);
  // "At once": a refusal does not wait behind the queue, so every refusal arrives before the
  // reply to the last request that was let in.
  const auto last_detected =
      std::find_if(replies.rbegin(), replies.rend(), Detected).base() - replies.begin();
  for (std::size_t i = static_cast<std::size_t>(last_detected); i < replies.size(); ++i) {
    EXPECT_TRUE(Detected(replies[i]))
        << "seq " << replies[i].seq << " refused after the last detection";
  }
  EXPECT_TRUE(graspd.process().Running());
  // ...and graspd serves the next request normally.
  const std::optional<messaging::DetectReply> after = raw.Ask(encoded.sample(), 5, kRequests + 1);
  ASSERT_TRUE(after.has_value());
  EXPECT_TRUE(Detected(*after)) << after->message;
}

TEST(GraspdFaults, SigtermWithRequestsQueuedAnswersEachOneThenExitsZero) {
  TempDir dir;
  RenderScene(dir / "scene", 22);
  const fs::path config =
      EditedGraspdConfig(dir / "graspd.yaml", {{"status_period_s: 1.0", "status_period_s: 0.1"}});
  GraspdProcess graspd(kDomainSigtermQueued, {"--source", "inline"}, dir / "graspd.log", config);
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const dds::Participant participant(kDomainSigtermQueued);
  RawRequester raw(participant);
  ASSERT_TRUE(raw.WaitForGraspd());
  messaging::DetectRequest request;
  request.frame = SceneFrame(dir / "scene");
  const messaging::EncodedRequest encoded(request);

  const dds::Topic status_topic(participant, cranepick_msg_GraspdStatus_desc,
                                idl::kGraspdStatusTopic);
  dds::Reader<cranepick_msg_GraspdStatus> status(participant, status_topic, dds::LatestOnlyQos());

  constexpr int kRequests = 12;
  for (int seq = 1; seq <= kRequests; ++seq) raw.Send(encoded.sample(), 6, seq);
  // Stop graspd once it holds every request: answered, running (one) or queued, as its status
  // says. (A request still on the wire when a process ends is lost to it, as to a killed one; the
  // client's timeout is for those.)
  // One status sample is one moment: its replies sent, its queue and (the queue not being
  // empty) one request running.
  std::uint32_t queued = 0;
  std::uint64_t answered = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        status.TakeEach([&](const cranepick_msg_GraspdStatus& s, const dds_sample_info_t&) {
          queued = s.queued;
          answered = s.requests - raw.probe_replies();
        });
        return answered + queued + 1 >= kRequests && queued > 0;
      },
      120s))
      << answered << " replies, " << queued << " queued\n"
      << graspd.Log();
  graspd.process().Signal(SIGTERM);
  const std::vector<messaging::DetectReply> replies = Collect(raw, kRequests, 120s);
  EXPECT_EQ(graspd.WaitExit(), 0) << graspd.Log();

  std::string seqs;
  for (const messaging::DetectReply& reply : replies) seqs += " " + std::to_string(reply.seq);
  ASSERT_EQ(replies.size(), static_cast<std::size_t>(kRequests)) << "replies to" << seqs << "\n"
                                                                 << graspd.Log();
  std::map<std::int64_t, int> per_seq;
  int refused = 0;
  for (const messaging::DetectReply& reply : replies) {
    ++per_seq[reply.seq];
    if (!Detected(reply)) {
      EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
      EXPECT_EQ(reply.message, "graspd is stopping");
      ++refused;
    }
  }
  EXPECT_EQ(per_seq.size(), static_cast<std::size_t>(kRequests)) << "none vanished";
  // Those queued when SIGTERM came are refused (the one running may finish).
  EXPECT_GE(refused, static_cast<int>(queued) - 1);
  EXPECT_GE(refused, 1);
  EXPECT_THAT(graspd.Log(), HasSubstr("SIGTERM: stopping"));
}

TEST(GraspdFaults, AFrameReadThatNeverReturnsStopsTheWatchdogPingsUntilItDoes) {
  TempDir dir;
  RenderScene(dir / "scene", 23);
  // The frames directory of the files source, its colour image a FIFO: reading it blocks until
  // someone writes, as a read from a dead network mount does.
  const fs::path frames = dir / "frames";
  fs::create_directories(frames);
  fs::copy_file(dir / "scene" / "depth.png", frames / "depth.png");
  fs::copy_file(dir / "scene" / "scene.json", frames / "scene.json");
  ASSERT_EQ(mkfifo((frames / "rgb.png").c_str(), 0600), 0);
  const fs::path config = EditedGraspdConfig(
      dir / "graspd.yaml",
      {{"stuck_after_s: 60", "stuck_after_s: 1"}, {"wait_s: 2.0", "wait_s: 0.5"}});

  NotifySocket notify(dir / "notify.sock");
  setenv("NOTIFY_SOCKET", (dir / "notify.sock").c_str(), 1);
  setenv("WATCHDOG_USEC", "200000", 1);  // a ping every 100 ms
  GraspdProcess graspd(kDomainStuck, {"--source", "files", "--frames-dir", frames.string()},
                       dir / "graspd.log", config);
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  ASSERT_TRUE(notify.WaitFor("READY=1", 60s)) << notify.received() << graspd.Log();
  ASSERT_TRUE(notify.WaitFor("WATCHDOG=1", 30s)) << notify.received();

  const dds::Participant participant(kDomainStuck);
  RawRequester raw(participant);
  ASSERT_TRUE(raw.WaitForGraspd());
  // Sent again (a new seq) if graspd has not taken it within 10 s: on a loaded machine a request
  // has been seen to go missing here; the stall is what this test is about. Each one sent is
  // answered once the read returns.
  int sent = 0;
  const auto stalled = [&] {
    return graspd.Log().find("no more watchdog pings") != std::string::npos;
  };
  while (sent < 5 && !stalled()) {
    raw.Send(messaging::EncodedRequest(messaging::DetectRequest{}).sample(), 7, ++sent);
    WaitFor(stalled, 10s);
  }
  ASSERT_TRUE(stalled()) << sent << " requests sent\n" << graspd.Log();
  EXPECT_THAT(graspd.Log(), HasSubstr("one request has run longer than 1000 ms"));
  // Stuck: no ping for several watchdog periods (systemd would now kill and restart graspd).
  notify.Clear();
  EXPECT_EQ(notify.Count("WATCHDOG=1", 1500ms), 0) << notify.received() << graspd.Log();
  EXPECT_TRUE(graspd.process().Running());

  // The read returns (the mount comes back): the request is answered and the pings resume.
  // OpenCV opens the file twice (its format, then the image): a regular file takes the FIFO's
  // place first, then the blocked first open gets the PNG's bytes through the FIFO.
  ASSERT_EQ(link((frames / "rgb.png").c_str(), (dir / "held.fifo").c_str()), 0);
  fs::copy_file(dir / "scene" / "rgb.png", frames / "rgb.png.new");
  fs::rename(frames / "rgb.png.new", frames / "rgb.png");
  {
    const std::string png = cranepick::testing::ReadFile(dir / "scene" / "rgb.png");
    const auto old_handler = signal(SIGPIPE, SIG_IGN);  // graspd closes after the format's bytes
    const int fd = open((dir / "held.fifo").c_str(), O_WRONLY | O_CLOEXEC);
    ASSERT_GE(fd, 0);
    for (std::size_t done = 0; done < png.size();) {
      const ssize_t n = write(fd, png.data() + done, png.size() - done);
      if (n <= 0) break;  // EPIPE: the reader has what it wanted
      done += static_cast<std::size_t>(n);
    }
    close(fd);
    signal(SIGPIPE, old_handler);
  }
  const std::vector<messaging::DetectReply> replies = Collect(raw, 1, 120s);
  ASSERT_GE(replies.size(), 1u) << graspd.Log();
  EXPECT_TRUE(Detected(replies[0])) << replies[0].message;
  if (sent > 1) std::fprintf(stderr, "graspd_fault_test: the stall needed %d requests\n", sent);
  EXPECT_TRUE(notify.WaitFor("WATCHDOG=1", 30s)) << notify.received();
}

TEST(GraspdFaults, CameraFramesFromTheWrongCameraStaleOrStoppedAreRefusedByName) {
  TempDir dir;
  RenderScene(dir / "scene", 24);
  const detection::RgbdFrame frame = SceneFrame(dir / "scene");
  GraspdProcess graspd(kDomainBadFrames, {"--source", "dds"}, dir / "graspd.log");
  ASSERT_TRUE(graspd.WaitReady()) << graspd.Log();
  const dds::Participant participant(kDomainBadFrames);
  messaging::DetectClient client(participant);
  const messaging::CameraPublisher camera(participant);
  ASSERT_TRUE(camera.WaitForSubscribers(1, 30s));

  // Publishes `f` every 100 ms (stamped by `stamp`) while requests are answered, and returns the
  // first reply that is not `previous` (the refusal of the frames before: they stay the newest
  // until the first of these has reached graspd, which takes longer on a loaded machine).
  std::string previous = "no camera frame";
  const auto detect_while_publishing = [&](detection::RgbdFrame f, auto stamp) {
    std::atomic<bool> stop{false};
    std::thread publisher([&] {
      while (!stop) {
        f.stamp_s = stamp();
        camera.Publish(f);
        std::this_thread::sleep_for(100ms);
      }
    });
    messaging::DetectReply reply;
    for (int attempt = 0; attempt < 50; ++attempt) {
      reply = client.Detect(messaging::DetectRequest{}, 120s);
      if (reply.message.find(previous) == std::string::npos) break;
      std::this_thread::sleep_for(200ms);
    }
    stop = true;
    publisher.join();
    return reply;
  };
  const auto now = [] { return WallClockSeconds(); };

  detection::RgbdFrame other = frame;
  other.frame_id = "zed-workshop";
  messaging::DetectReply reply = detect_while_publishing(other, now);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(
      reply.message,
      HasSubstr("frame from camera 'zed-workshop', not from 'zed-ceiling' (frames.frame_id)"));

  previous = "frames.frame_id";
  reply = detect_while_publishing(frame, [] { return WallClockSeconds() - 60.0; });
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message,
              HasSubstr("behind graspd's clock by more than 5.000 s (frames.max_stamp_skew_s)"));

  previous = "behind graspd's clock";
  reply = detect_while_publishing(frame, [] { return WallClockSeconds() + 60.0; });
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("ahead of graspd's clock by more than 5.000 s"));

  // The right camera, on time: detected on.
  previous = "ahead of graspd's clock";
  reply = detect_while_publishing(frame, now);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kOk) << reply.message;
  EXPECT_EQ(reply.frame_id, "zed-ceiling");

  // The camera stops: after frames.max_age_s the newest frame no longer counts.
  std::this_thread::sleep_for(1500ms);
  reply = client.Detect(messaging::DetectRequest{}, 120s);
  EXPECT_EQ(reply.status, messaging::DetectStatus::kError);
  EXPECT_THAT(reply.message, HasSubstr("no camera frame on camera/rgbd younger than 1000 ms"));
  EXPECT_THAT(reply.message, HasSubstr("the newest arrived"));

  // Each kind of refusal is logged once, not at frame rate.
  const std::string log = graspd.Log();
  std::size_t count = 0;
  const std::string warning = "camera/rgbd: frame from camera 'zed-workshop'";
  for (std::size_t at = log.find(warning); at != std::string::npos;
       at = log.find(warning, at + 1)) {
    ++count;
  }
  EXPECT_EQ(count, 1u) << log;
  EXPECT_TRUE(graspd.process().Running());
}

}  // namespace
}  // namespace cranepick::service
