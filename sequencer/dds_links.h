#pragma once

/// @file
/// The sequencer's DDS side: the production detection source (graspd through
/// messaging::DetectClient) and the monitor that publishes `crane/state` and `crane/pick_events`.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

#include "cranepick_idl/CraneState.h"
#include "messaging/dds.h"
#include "messaging/detect_client.h"
#include "messaging/messages.h"
#include "plc/client.h"
#include "sequencer/detection_source.h"
#include "sequencer/sequencer.h"

namespace cranepick::sequencer {

/// A graspd reply as the sequencer reads it: every candidate (rejected ones with passed false),
/// the status, and the frame's stamp.
Detection ToDetection(const messaging::DetectReply& reply);

/// Asks graspd over DDS for grasps on its newest frame.
class DdsDetectionSource final : public DetectionSource {
 public:
  /// `participant` must outlive the source.
  explicit DdsDetectionSource(const dds::Participant& participant);

  /// Throws DetectionTimeout (with DetectClient's message) when graspd is not there or does not
  /// answer within `timeout`.
  Detection Detect(const DetectionQuery& query, std::chrono::milliseconds timeout) override;

 private:
  messaging::DetectClient client_;
};

/// The CraneState sample for a feedback sample (nullopt: zeros and status 0), the client's
/// setpoints, link state and counters and the sequencer's state name. `state` and `link` must
/// outlive the sample.
cranepick_msg_CraneState MakeCraneState(const std::optional<plc::FeedbackSample>& feedback,
                                        const plc::AxisValues& setpoints, const std::string& state,
                                        const std::string& link, const plc::ClientStats& stats,
                                        double stamp_s);

/// Publishes the crane's state at a fixed rate (LatestOnlyQos: monitors want the newest) and
/// every pick event as it happens (ReliableQos, volatile: monitors and the world must be up
/// before the events they want). An observer of the Sequencer; its state thread runs from
/// construction to destruction. A failing DDS write is reported once on stderr and never reaches
/// the sequencer.
class DdsMonitor final : public SequencerObserver {
 public:
  /// `participant` and `client` must outlive the monitor.
  DdsMonitor(const dds::Participant& participant, const plc::Client& client, double state_rate_hz);
  ~DdsMonitor() override;
  DdsMonitor(const DdsMonitor&) = delete;
  DdsMonitor& operator=(const DdsMonitor&) = delete;

  void OnState(std::string_view state) override;
  void OnPickEvent(const PickEvent& event) override;

  /// Samples published so far (state, events).
  std::uint64_t states_published() const { return states_published_.load(); }

 private:
  void PublishState();
  void Warn(const std::string& what);

  const plc::Client& client_;
  dds::Topic state_topic_;
  dds::Topic event_topic_;
  dds::Writer<cranepick_msg_CraneState> state_writer_;
  dds::Writer<cranepick_msg_PickEvent> event_writer_;
  std::chrono::nanoseconds period_;
  mutable std::mutex mutex_;
  std::string state_ = "idle";
  std::condition_variable wake_;
  bool running_ = true;  // guarded by mutex_
  std::atomic<std::uint64_t> states_published_{0};
  std::atomic<bool> warned_{false};
  std::thread thread_;
};

}  // namespace cranepick::sequencer
