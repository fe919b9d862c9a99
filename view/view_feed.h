#pragma once

/// @file
/// crane-view's DDS side: readers of every topic the page shows (camera/rgbd, the detection
/// replies, crane/state, crane/pick_events, sim/world_events, graspd/status), read-only, feeding
/// a ViewModel from a thread of its own. It writes nothing: no topic of crane-view's exists.

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>

#include "messaging/dds.h"
#include "view/view_model.h"

namespace cranepick::view {

struct ViewFeedOptions {
  /// Frames are JPEG-encoded for the page at most this often (the camera may publish faster).
  double max_frame_rate_hz = 10.0;
};

class ViewFeed {
 public:
  /// Creates the readers on `participant` (which must outlive the feed) and starts reading.
  ViewFeed(const dds::Participant& participant, ViewModel& model, ViewFeedOptions options);
  ~ViewFeed();
  ViewFeed(const ViewFeed&) = delete;
  ViewFeed& operator=(const ViewFeed&) = delete;

  /// Samples taken so far, every topic together (for the daemon's log and tests).
  std::uint64_t samples() const { return samples_.load(); }
  /// Camera frames taken so far (each is shown, or replaced by a newer one within the rate limit).
  std::uint64_t frames() const { return frames_.load(); }
  /// The newest problem with a sample (a frame or reply that did not decode); empty when none.
  std::string last_problem() const;

 private:
  struct Readers;
  void Loop();

  ViewModel& model_;
  const ViewFeedOptions options_;
  std::unique_ptr<Readers> readers_;
  std::atomic<bool> running_{true};
  std::atomic<std::uint64_t> samples_{0};
  std::atomic<std::uint64_t> frames_{0};
  mutable std::mutex problem_mutex_;
  std::string problem_;
  std::thread thread_;
};

}  // namespace cranepick::view
