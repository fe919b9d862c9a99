#include "sequencer/dds_links.h"

#include <algorithm>
#include <cstdio>
#include <string>

#include "idl/topics.h"

namespace cranepick::sequencer {

namespace {

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

DetectionStatus ToStatus(messaging::DetectStatus status) {
  switch (status) {
    case messaging::DetectStatus::kOk:
      return DetectionStatus::kOk;
    case messaging::DetectStatus::kNoGrasp:
      return DetectionStatus::kNoGrasp;
    case messaging::DetectStatus::kError:
      break;
  }
  return DetectionStatus::kError;
}

}  // namespace

Detection ToDetection(const messaging::DetectReply& reply) {
  Detection detection;
  detection.status = ToStatus(reply.status);
  detection.message = reply.message;
  detection.model_id = reply.model_id;
  detection.frame_stamp_s = reply.frame_stamp_s;
  detection.candidates.reserve(reply.candidates.size());
  for (const detection::Candidate& c : reply.candidates) {
    DetectedGrasp g;
    g.grasp.p_WG = c.p_WG;
    g.grasp.yaw = c.yaw_W;
    g.grasp.opening = c.opening_m;
    g.grasp.p_W_centroid = c.p_W_centroid;
    g.score = c.score;
    g.diameter = c.diameter_m;
    g.passed = c.passed;
    g.rejection = c.rejection;
    detection.candidates.push_back(std::move(g));
  }
  return detection;
}

DdsDetectionSource::DdsDetectionSource(const dds::Participant& participant)
    : client_(participant) {}

Detection DdsDetectionSource::Detect(const DetectionQuery& query,
                                     std::chrono::milliseconds timeout) {
  messaging::DetectRequest request;
  request.max_candidates = query.max_candidates;
  try {
    return ToDetection(client_.Detect(request, timeout));
  } catch (const messaging::DetectTimeout& e) {
    throw DetectionTimeout(e.what());
  }
}

cranepick_msg_CraneState MakeCraneState(const std::optional<plc::FeedbackSample>& feedback,
                                        const plc::AxisValues& setpoints, const std::string& state,
                                        const std::string& link, const plc::ClientStats& stats,
                                        double stamp_s) {
  cranepick_msg_CraneState sample{};
  sample.stamp_s = stamp_s;
  for (int i = 0; i < plc::kNumAxes; ++i) {
    sample.joints_measured[i] = feedback ? feedback->feedback.joint[i] : 0.0;
    sample.joints_setpoint[i] = setpoints[i];
  }
  sample.plc_status = feedback ? feedback->feedback.status : 0;
  // The C sample does not write through its strings.
  sample.sequencer_state = const_cast<char*>(state.c_str());
  sample.plc_link = const_cast<char*>(link.c_str());
  sample.plc_cycles = stats.cycles;
  sample.plc_missed = stats.missed;
  sample.plc_timeouts = stats.timeouts;
  sample.plc_reconnects = stats.reconnects;
  return sample;
}

DdsMonitor::DdsMonitor(const dds::Participant& participant, const plc::Client& client,
                       double state_rate_hz)
    : client_(client),
      state_topic_(participant, cranepick_msg_CraneState_desc, idl::kCraneStateTopic),
      event_topic_(participant, cranepick_msg_PickEvent_desc, idl::kPickEventTopic),
      state_writer_(participant, state_topic_, dds::LatestOnlyQos()),
      event_writer_(participant, event_topic_, dds::ReliableQos(64)),
      period_(std::chrono::duration_cast<std::chrono::nanoseconds>(
          std::chrono::duration<double>(1.0 / state_rate_hz))) {
  thread_ = std::thread([this] {
    std::unique_lock lock(mutex_);
    while (running_) {
      lock.unlock();
      PublishState();
      lock.lock();
      wake_.wait_for(lock, period_, [this] { return !running_; });
    }
  });
}

DdsMonitor::~DdsMonitor() {
  {
    const std::lock_guard lock(mutex_);
    running_ = false;
  }
  wake_.notify_all();
  thread_.join();
}

void DdsMonitor::PublishState() {
  std::string state;
  {
    const std::lock_guard lock(mutex_);
    state = state_;
  }
  try {
    const std::string link(plc::LinkStateName(client_.state()));
    state_writer_.Write(MakeCraneState(client_.LatestFeedback(), client_.target(), state, link,
                                       client_.stats(), UnixNow()));
    ++states_published_;
  } catch (const dds::DdsError& e) {
    Warn(e.what());
  }
}

void DdsMonitor::Warn(const std::string& what) {
  // Monitoring must never stop the crane: a failed write is reported once and dropped.
  if (!warned_.exchange(true)) {
    std::fprintf(stderr, "crane-sequencer: warning: monitoring write failed: %s\n", what.c_str());
  }
}

void DdsMonitor::OnState(std::string_view state) {
  {
    const std::lock_guard lock(mutex_);
    state_ = std::string(state);
  }
  wake_.notify_all();  // a state change goes out at once
}

void DdsMonitor::OnPickEvent(const PickEvent& event) {
  cranepick_msg_PickEvent sample{};
  sample.stamp_s = UnixNow();
  sample.attempt = static_cast<std::uint32_t>(std::max(event.attempt, 0));
  // The C sample does not write through its strings.
  sample.run_id = const_cast<char*>(event.run_id.c_str());
  sample.phase = const_cast<char*>(event.phase.c_str());
  sample.outcome = const_cast<char*>(event.outcome.c_str());
  if (event.grasp) {
    const kinematics::GraspInW& g = event.grasp->grasp;
    sample.p_WG = cranepick_msg_Vector3{g.p_WG.x(), g.p_WG.y(), g.p_WG.z()};
    sample.yaw_W_rad = g.yaw;
    sample.opening_m = g.opening;
  }
  try {
    event_writer_.Write(sample);
  } catch (const dds::DdsError& e) {
    Warn(e.what());
  }
}

}  // namespace cranepick::sequencer
