#include "messaging/camera_topic.h"

#include <string>

#include "idl/topics.h"
#include "messaging/messages.h"

namespace cranepick::messaging {

CameraPublisher::CameraPublisher(const dds::Participant& participant)
    : topic_(participant, cranepick_msg_RgbdFrame_desc, idl::kCameraTopic),
      writer_(participant, topic_, dds::LatestOnlyQos()) {}

void CameraPublisher::Publish(const camera::RgbdFrame& frame) const {
  const EncodedFrame encoded(frame);
  writer_.Write(encoded.sample());
}

CameraSubscriber::CameraSubscriber(const dds::Participant& participant)
    : topic_(participant, cranepick_msg_RgbdFrame_desc, idl::kCameraTopic),
      reader_(participant, topic_, dds::LatestOnlyQos()),
      frame_ready_(reader_),
      waitset_(participant) {
  waitset_.Attach(frame_ready_, 1);
}

std::optional<camera::RgbdFrame> CameraSubscriber::TakeNewest() const {
  camera::RgbdFrame frame;
  if (!TakeNewestInto(frame)) return std::nullopt;
  return frame;
}

bool CameraSubscriber::TakeNewestInto(camera::RgbdFrame& frame) const {
  // Keep-last 1 holds one frame per writer: with several writers a take can see several; the
  // newest by source timestamp wins. Samples are Cyclone's loan, so each newer one is decoded at
  // once (a bad one remembered as its error, thrown only if it stays the newest; DecodeFrameInto
  // throws before it writes, so `frame` keeps the last good one meanwhile).
  std::string error;
  bool any = false;
  bool decoded = false;
  dds_time_t newest_time = 0;
  reader_.TakeEach(
      [&](const cranepick_msg_RgbdFrame& sample, const dds_sample_info_t& info) {
        if (any && info.source_timestamp < newest_time) return;
        any = true;
        newest_time = info.source_timestamp;
        try {
          DecodeFrameInto(sample, frame);
          decoded = true;
          error.clear();
        } catch (const camera::FrameError& e) {
          decoded = false;
          error = e.what();
        }
      },
      8);
  if (any && !decoded) throw camera::FrameError(error);
  return decoded;
}

std::optional<camera::RgbdFrame> CameraSubscriber::WaitForFrame(
    std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (std::optional<camera::RgbdFrame> frame = TakeNewest()) return frame;
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) return std::nullopt;
    waitset_.Wait(left);
  }
}

}  // namespace cranepick::messaging
