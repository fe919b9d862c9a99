#include "view/view_feed.h"

#include <algorithm>
#include <optional>
#include <stdexcept>

#include "cranepick_idl/CraneState.h"
#include "cranepick_idl/DetectGrasps.h"
#include "cranepick_idl/GraspdStatus.h"
#include "cranepick_idl/WorldEvent.h"
#include "idl/topics.h"
#include "messaging/camera_topic.h"
#include "messaging/messages.h"

namespace cranepick::view {
namespace {

using Reply = cranepick_srv_dds__DetectGrasps_Response_;

enum Trigger : dds_attach_t { kFrames = 1, kReplies, kStates, kPicks, kWorld, kGraspd, kStop };

std::string Text(const char* s) { return s == nullptr ? std::string() : std::string(s); }

}  // namespace

/// The readers, with the QoS their writers use (a reliable reader never matches a best-effort
/// writer): latest-only for state-like topics, reliable for events and replies.
struct ViewFeed::Readers {
  explicit Readers(const dds::Participant& participant)
      : camera(participant),
        reply_topic(participant, cranepick_srv_dds__DetectGrasps_Response__desc,
                    idl::kDetectReplyTopic),
        state_topic(participant, cranepick_msg_CraneState_desc, idl::kCraneStateTopic),
        pick_topic(participant, cranepick_msg_PickEvent_desc, idl::kPickEventTopic),
        world_topic(participant, cranepick_msg_WorldEvent_desc, idl::kWorldEventTopic),
        graspd_topic(participant, cranepick_msg_GraspdStatus_desc, idl::kGraspdStatusTopic),
        replies(participant, reply_topic, dds::ReliableQos(16)),
        states(participant, state_topic, dds::LatestOnlyQos()),
        picks(participant, pick_topic, dds::ReliableQos(64)),
        world(participant, world_topic, dds::ReliableQos(64)),
        graspd(participant, graspd_topic, dds::LatestOnlyQos()),
        frame_ready(camera.reader()),
        reply_ready(replies),
        state_ready(states),
        pick_ready(picks),
        world_ready(world),
        graspd_ready(graspd),
        stop(participant),
        waitset(participant) {
    waitset.Attach(frame_ready, kFrames);
    waitset.Attach(reply_ready, kReplies);
    waitset.Attach(state_ready, kStates);
    waitset.Attach(pick_ready, kPicks);
    waitset.Attach(world_ready, kWorld);
    waitset.Attach(graspd_ready, kGraspd);
    waitset.Attach(stop, kStop);
  }

  messaging::CameraSubscriber camera;
  dds::Topic reply_topic;
  dds::Topic state_topic;
  dds::Topic pick_topic;
  dds::Topic world_topic;
  dds::Topic graspd_topic;
  dds::Reader<Reply> replies;
  dds::Reader<cranepick_msg_CraneState> states;
  dds::Reader<cranepick_msg_PickEvent> picks;
  dds::Reader<cranepick_msg_WorldEvent> world;
  dds::Reader<cranepick_msg_GraspdStatus> graspd;
  dds::ReadCondition frame_ready;
  dds::ReadCondition reply_ready;
  dds::ReadCondition state_ready;
  dds::ReadCondition pick_ready;
  dds::ReadCondition world_ready;
  dds::ReadCondition graspd_ready;
  dds::GuardCondition stop;
  dds::WaitSet waitset;
};

ViewFeed::ViewFeed(const dds::Participant& participant, ViewModel& model, ViewFeedOptions options)
    : model_(model), options_(options), readers_(std::make_unique<Readers>(participant)) {
  if (!(options_.max_frame_rate_hz > 0.0)) {
    throw std::invalid_argument("crane-view: the frame rate must be positive");
  }
  thread_ = std::thread([this] { Loop(); });
}

ViewFeed::~ViewFeed() {
  running_ = false;
  readers_->stop.Trigger();
  thread_.join();
}

std::string ViewFeed::last_problem() const {
  const std::lock_guard lock(problem_mutex_);
  return problem_;
}

void ViewFeed::Loop() {
  const auto frame_period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / options_.max_frame_rate_hz));
  auto next_frame = std::chrono::steady_clock::now();
  const auto problem = [this](const std::string& what) {
    const std::lock_guard lock(problem_mutex_);
    problem_ = what;
  };
  Readers& r = *readers_;
  std::optional<camera::RgbdFrame> pending;  // the newest frame, held back by the rate limit
  double pending_received_s = 0.0;
  while (running_) {
    const auto now = std::chrono::steady_clock::now();
    r.waitset.Wait(pending ? std::max(std::chrono::nanoseconds(next_frame - now),
                                      std::chrono::nanoseconds::zero())
                           : std::chrono::nanoseconds(std::chrono::seconds(1)));
    if (!running_) break;
    // Every frame is taken as it comes (so the read condition clears); the newest is encoded for
    // the page when the rate allows.
    try {
      if (std::optional<camera::RgbdFrame> frame = r.camera.TakeNewest()) {
        pending = std::move(frame);
        pending_received_s = WallClockS();
        ++samples_;
        ++frames_;
      }
    } catch (const std::exception& e) {
      problem(std::string("camera/rgbd: ") + e.what());
    }
    if (pending && std::chrono::steady_clock::now() >= next_frame) {
      try {
        model_.OnFrame(*pending, pending_received_s);
      } catch (const std::exception& e) {
        problem(std::string("camera/rgbd: ") + e.what());
      }
      pending.reset();
      // 0.9 of the period after this one: a camera at exactly the limit's rate, its frames a
      // little early or late, is shown at its rate rather than at every other frame.
      next_frame = std::chrono::steady_clock::now() + frame_period * 9 / 10;
    }
    r.replies.TakeEach([&](const Reply& sample, const dds_sample_info_t&) {
      try {
        model_.OnReply(messaging::DecodeReply(sample));
        ++samples_;
      } catch (const std::exception& e) {
        problem(std::string("detection reply: ") + e.what());
      }
    });
    r.states.TakeEach([&](const cranepick_msg_CraneState& s, const dds_sample_info_t&) {
      CraneStateView v;
      v.stamp_s = s.stamp_s;
      for (int i = 0; i < kinematics::kNumJoints; ++i) {
        v.measured[i] = s.joints_measured[i];
        v.setpoint[i] = s.joints_setpoint[i];
      }
      v.plc_status = s.plc_status;
      v.sequencer_state = Text(s.sequencer_state);
      v.plc_link = Text(s.plc_link);
      v.plc_cycles = s.plc_cycles;
      v.plc_missed = s.plc_missed;
      v.plc_timeouts = s.plc_timeouts;
      v.plc_reconnects = s.plc_reconnects;
      model_.OnCraneState(v);
      ++samples_;
    });
    r.picks.TakeEach([&](const cranepick_msg_PickEvent& s, const dds_sample_info_t&) {
      PickEventView v;
      v.stamp_s = s.stamp_s;
      v.run_id = Text(s.run_id);
      v.attempt = static_cast<int>(s.attempt);
      v.phase = Text(s.phase);
      v.p_WG = Eigen::Vector3d(s.p_WG.x, s.p_WG.y, s.p_WG.z);
      v.yaw_W = s.yaw_W_rad;
      v.opening = s.opening_m;
      v.outcome = Text(s.outcome);
      model_.OnPickEvent(v);
      ++samples_;
    });
    r.world.TakeEach([&](const cranepick_msg_WorldEvent& s, const dds_sample_info_t&) {
      WorldEventView v;
      v.stamp_s = s.stamp_s;
      v.attempt = static_cast<int>(s.attempt);
      v.grasp = Text(s.kind) == "grasp";
      v.outcome = Text(s.outcome_reason);
      v.ideal_outcome = Text(s.ideal_outcome_reason);
      v.in_container = s.released_in_container;
      v.logs_left = static_cast<int>(s.logs_left);
      model_.OnWorldEvent(v);
      ++samples_;
    });
    r.graspd.TakeEach([&](const cranepick_msg_GraspdStatus& s, const dds_sample_info_t&) {
      GraspdStatusView v;
      v.stamp_s = s.stamp_s;
      v.state = Text(s.state);
      v.model_id = Text(s.model_id);
      v.requests = s.requests;
      v.errors = s.errors;
      v.queued = static_cast<int>(s.queued);
      v.last_pipeline_ms = s.last_pipeline_ms;
      model_.OnGraspdStatus(v);
      ++samples_;
    });
  }
}

}  // namespace cranepick::view
