#pragma once

/// @file
/// C++ values of the detection service's messages (`idl/cranepick_idl/DetectGrasps.idl`,
/// `RgbdFrame.idl`) and their conversions to and from the C samples that idlc generates.
///
/// Outgoing messages are built as Encoded* objects: each owns the payload buffers, strings and
/// arrays that its C sample points into, so nothing is copied twice and nothing leaks; they are
/// neither copyable nor movable (the sample points into the object). Incoming samples are decoded
/// to value types; a frame that cannot be used throws camera::FrameError naming the problem.

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "camera/frame_error.h"
#include "camera/rgbd_frame.h"
#include "cranepick_idl/DetectGrasps.h"
#include "cranepick_idl/RgbdFrame.h"
#include "detection/types.h"

namespace cranepick::messaging {

/// The reply's outcome (DESIGN.md §3).
enum class DetectStatus {
  kOk,       ///< at least one candidate passed the sanity checks
  kNoGrasp,  ///< the frame was fine, but no candidate passed (an empty scene)
  kError,    ///< nothing was detected; DetectReply::message says why
};

/// "OK", "NO_GRASP", "ERROR".
const char* ToString(DetectStatus status);

/// How masks travel in a reply.
enum class MaskEncoding { kRle, kPng };

/// A detection request. guid and seq are the ROS 2 request header; DetectClient fills them.
struct DetectRequest {
  std::uint64_t guid = 0;
  std::int64_t seq = 0;
  /// The frame to detect on; nullopt asks graspd for its newest frame (its frame source).
  std::optional<camera::RgbdFrame> frame;
  /// graspd examines candidates best first until this many passed the checks (≥ 1); the
  /// rejected ones examined on the way are in the reply too.
  int max_candidates = 5;
  cv::Rect roi;  ///< camera pixels; empty = the whole image
  bool return_masks = false;
  MaskEncoding mask_encoding = MaskEncoding::kRle;
};

/// Where the time of one request went, ms.
struct ReplyTiming {
  double queue_ms = 0.0;       ///< arrival at graspd to the start of its processing
  double frame_ms = 0.0;       ///< decoding or fetching the frame
  detection::Timing pipeline;  ///< the in-process pipeline (pipeline.total_ms its whole)
  double encode_ms = 0.0;      ///< building the reply
  double service_ms = 0.0;     ///< arrival to reply written
};

/// A detection reply.
struct DetectReply {
  std::uint64_t guid = 0;
  std::int64_t seq = 0;
  DetectStatus status = DetectStatus::kError;
  std::string message;
  /// By score, best first: at most DetectRequest::max_candidates that passed, and the rejected
  /// ones among them (passed false, rejection says why). The first one with passed true is the
  /// grasp to make (BestPassed()). Masks only when requested.
  std::vector<detection::Candidate> candidates;
  double frame_stamp_s = 0.0;
  std::string frame_id;
  std::string model_id;
  double foreground_fraction = 0.0;
  ReplyTiming timing;

  /// The best candidate that passed the checks, or nullptr.
  const detection::Candidate* BestPassed() const;
};

/// The status and message of a reply that carries a detection's candidates.
struct ReplyVerdict {
  DetectStatus status = DetectStatus::kNoGrasp;
  std::string message;
};

/// graspd's verdict on the candidates of one detection: OK ("N of M candidates passed the
/// checks") when at least one passed the sanity checks, NO_GRASP otherwise (none in the frame,
/// or every one rejected).
ReplyVerdict VerdictOn(const std::vector<detection::Candidate>& candidates);

/// An RgbdFrame sample over a camera::RgbdFrame: colour as bgr8, depth as 32FC1 (metres, NaN
/// invalid), both referring to copies this object owns. Throws camera::FrameError for a
/// colour image that is not CV_8UC3, a depth image that is not CV_32F of the same size, or an
/// image size that differs from the intrinsics.
class EncodedFrame final {
 public:
  explicit EncodedFrame(const camera::RgbdFrame& frame);
  EncodedFrame(const EncodedFrame&) = delete;
  EncodedFrame& operator=(const EncodedFrame&) = delete;

  const cranepick_msg_RgbdFrame& sample() const { return sample_; }

 private:
  friend class EncodedRequest;
  /// Fills `sample` with pointers into this object.
  void FillSample(cranepick_msg_RgbdFrame& sample) const;

  std::string frame_id_;
  std::string colour_encoding_ = "bgr8";
  std::string depth_encoding_ = "32FC1";
  std::vector<std::uint8_t> colour_;
  std::vector<std::uint8_t> depth_;
  cranepick_msg_RgbdFrame sample_{};
};

/// Converts a received frame. Throws camera::FrameError naming the problem: an unknown
/// encoding (colour must be "bgr8", depth "32FC1" or "16UC1"), a payload whose size does not
/// match the intrinsics, a zero or oversized image, or a pose that is not finite or whose
/// quaternion is not of unit length.
camera::RgbdFrame DecodeFrame(const cranepick_msg_RgbdFrame& sample);

/// DecodeFrame into `frame`, reusing its images' buffers where they are of the sample's size and
/// type and no other cv::Mat shares them (a shared buffer is left to its other holders and a new
/// one allocated). A receiver at frame rate then allocates nothing in the steady state. Throws as
/// DecodeFrame, before `frame` is touched.
void DecodeFrameInto(const cranepick_msg_RgbdFrame& sample, camera::RgbdFrame& frame);

/// A request sample.
class EncodedRequest final {
 public:
  explicit EncodedRequest(const DetectRequest& request);
  EncodedRequest(const EncodedRequest&) = delete;
  EncodedRequest& operator=(const EncodedRequest&) = delete;

  const cranepick_srv_dds__DetectGrasps_Request_& sample() const { return sample_; }

 private:
  std::optional<EncodedFrame> frame_;
  std::string empty_;
  cranepick_srv_dds__DetectGrasps_Request_ sample_{};
};

/// Converts a received request. Throws camera::FrameError for a bad inline frame and
/// std::invalid_argument naming the field for other bad values (max_candidates 0, an unknown
/// mask encoding).
DetectRequest DecodeRequest(const cranepick_srv_dds__DetectGrasps_Request_& sample);

/// A reply sample. Masks are encoded as the reply's `mask_encoding` says.
class EncodedReply final {
 public:
  EncodedReply(const DetectReply& reply, MaskEncoding mask_encoding);
  EncodedReply(const EncodedReply&) = delete;
  EncodedReply& operator=(const EncodedReply&) = delete;

  const cranepick_srv_dds__DetectGrasps_Response_& sample() const { return sample_; }
  /// Sets the timing fields known only once the reply is built (ms).
  void SetReplyTiming(double encode_ms, double service_ms);

 private:
  std::deque<std::string> strings_;  // a deque keeps the addresses of earlier elements
  std::deque<std::vector<std::uint32_t>> rles_;
  std::deque<std::vector<std::uint8_t>> pngs_;
  std::vector<cranepick_srv_dds__GraspCandidate> candidates_;
  cranepick_srv_dds__DetectGrasps_Response_ sample_{};
};

/// Converts a received reply; masks are decoded to CV_8U 0/255 images. Throws
/// std::invalid_argument when a mask does not decode to its stated size.
DetectReply DecodeReply(const cranepick_srv_dds__DetectGrasps_Response_& sample);

/// Run lengths of a CV_8U mask (non-zero = instance) over its row-major pixels, alternating
/// background and instance and starting with background (a leading 0 when the first pixel is
/// instance). The counts sum to the pixel count.
std::vector<std::uint32_t> EncodeRle(const cv::Mat& mask);
/// The mask of EncodeRle's runs, CV_8U 0/255 of `size`. Throws std::invalid_argument when the
/// runs do not sum to the pixel count.
cv::Mat DecodeRle(const std::vector<std::uint32_t>& runs, cv::Size size);

}  // namespace cranepick::messaging
