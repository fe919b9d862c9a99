#pragma once

/// @file
/// Camera frames on DDS topic `camera/rgbd` (DESIGN.md §3): the publisher of a camera driver or
/// the simulated world, the subscriber of graspd. QoS dds::LatestOnlyQos(): reliable, keep-last
/// 1, volatile (docs/service.md explains why).

#include <chrono>
#include <optional>

#include "camera/frame_error.h"
#include "camera/rgbd_frame.h"
#include "cranepick_idl/RgbdFrame.h"
#include "detection/types.h"
#include "messaging/dds.h"

namespace cranepick::messaging {

/// Publishes camera::RgbdFrame values. Non-copyable.
class CameraPublisher final {
 public:
  /// `participant` must outlive the publisher.
  explicit CameraPublisher(const dds::Participant& participant);
  CameraPublisher(const CameraPublisher&) = delete;
  CameraPublisher& operator=(const CameraPublisher&) = delete;

  /// Publishes `frame` (colour as bgr8, depth as 32FC1). Throws camera::FrameError for a frame
  /// that cannot be encoded (see EncodedFrame), DdsError for a failing write.
  void Publish(const camera::RgbdFrame& frame) const;

  /// Subscribers currently matched.
  std::uint32_t MatchedSubscribers() const { return writer_.MatchedReaders(); }
  /// Waits until at least `count` subscribers match; false after `timeout`.
  bool WaitForSubscribers(std::uint32_t count, std::chrono::milliseconds timeout) const {
    return writer_.WaitForReaders(count, timeout);
  }

 private:
  dds::Topic topic_;
  dds::Writer<cranepick_msg_RgbdFrame> writer_;
};

/// Receives frames, keeping only the newest. Non-copyable.
class CameraSubscriber final {
 public:
  /// `participant` must outlive the subscriber.
  explicit CameraSubscriber(const dds::Participant& participant);
  CameraSubscriber(const CameraSubscriber&) = delete;
  CameraSubscriber& operator=(const CameraSubscriber&) = delete;

  /// Takes every frame received since the last call and returns the newest one; nullopt when
  /// none came. Throws camera::FrameError (see DecodeFrame) when the newest is unusable.
  std::optional<camera::RgbdFrame> TakeNewest() const;
  /// TakeNewest into `frame` (DecodeFrameInto: its buffers reused where nothing else holds
  /// them); false, and `frame` untouched, when none came. Throws as TakeNewest (`frame` may then
  /// hold an older good sample of the same take).
  bool TakeNewestInto(camera::RgbdFrame& frame) const;
  /// Waits until a frame arrives and returns it (TakeNewest after a wait); nullopt after
  /// `timeout`.
  std::optional<camera::RgbdFrame> WaitForFrame(std::chrono::milliseconds timeout) const;

  /// The reader, for attaching a dds::ReadCondition to the caller's waitset.
  const dds::Entity& reader() const { return reader_; }

 private:
  dds::Topic topic_;
  dds::Reader<cranepick_msg_RgbdFrame> reader_;
  dds::ReadCondition frame_ready_;
  dds::WaitSet waitset_;
};

}  // namespace cranepick::messaging
