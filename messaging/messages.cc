#include "messaging/messages.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string_view>

#include <opencv2/imgcodecs.hpp>

namespace cranepick::messaging {

static_assert(std::endian::native == std::endian::little,
              "the RgbdFrame payloads are little-endian and copied as they are in memory");

namespace {

/// Larger images than this are refused before any allocation (a 16k × 16k camera is far beyond
/// any crane camera; the bound stops a corrupt header from asking for gigabytes).
constexpr std::uint64_t kMaxPixels = 16384ull * 16384ull;

char* CString(const std::string& s) { return const_cast<char*>(s.c_str()); }

std::string Describe(const cranepick_msg_CameraIntrinsics& k) {
  return std::to_string(k.width) + "x" + std::to_string(k.height);
}

template <typename Sequence, typename Element>
Sequence View(const std::vector<Element>& elements) {
  Sequence sequence{};
  sequence._maximum = static_cast<std::uint32_t>(elements.size());
  sequence._length = static_cast<std::uint32_t>(elements.size());
  sequence._buffer = const_cast<Element*>(elements.data());
  sequence._release = false;
  return sequence;
}

std::string Text(const char* s) { return s == nullptr ? std::string() : std::string(s); }

}  // namespace

const char* ToString(DetectStatus status) {
  switch (status) {
    case DetectStatus::kOk:
      return "OK";
    case DetectStatus::kNoGrasp:
      return "NO_GRASP";
    case DetectStatus::kError:
      return "ERROR";
  }
  return "?";
}

const detection::Candidate* DetectReply::BestPassed() const {
  for (const detection::Candidate& candidate : candidates) {
    if (candidate.passed) return &candidate;
  }
  return nullptr;
}

ReplyVerdict VerdictOn(const std::vector<detection::Candidate>& candidates) {
  std::size_t passed = 0;
  for (const detection::Candidate& c : candidates) passed += c.passed ? 1 : 0;
  if (passed > 0) {
    return {DetectStatus::kOk, std::to_string(passed) + " of " + std::to_string(candidates.size()) +
                                   " candidates passed the checks"};
  }
  return {DetectStatus::kNoGrasp, candidates.empty()
                                      ? "no grasp candidate in the frame"
                                      : "no candidate passed the checks (" +
                                            std::to_string(candidates.size()) + " rejected)"};
}

EncodedFrame::EncodedFrame(const camera::RgbdFrame& frame) : frame_id_(frame.frame_id) {
  if (frame.bgr.type() != CV_8UC3) {
    throw camera::FrameError("camera frame: colour image must be CV_8UC3 (bgr8), has type " +
                             std::to_string(frame.bgr.type()));
  }
  if (frame.depth.type() != CV_32FC1 || frame.depth.size() != frame.bgr.size()) {
    throw camera::FrameError("camera frame: depth must be CV_32F of the colour image's size " +
                             std::to_string(frame.bgr.cols) + "x" + std::to_string(frame.bgr.rows));
  }
  if (frame.bgr.cols != frame.intrinsics.width || frame.bgr.rows != frame.intrinsics.height) {
    throw camera::FrameError("camera frame: image " + std::to_string(frame.bgr.cols) + "x" +
                             std::to_string(frame.bgr.rows) + " but intrinsics " +
                             std::to_string(frame.intrinsics.width) + "x" +
                             std::to_string(frame.intrinsics.height));
  }
  const cv::Mat bgr = frame.bgr.isContinuous() ? frame.bgr : frame.bgr.clone();
  const cv::Mat depth = frame.depth.isContinuous() ? frame.depth : frame.depth.clone();
  colour_.assign(bgr.data, bgr.data + bgr.total() * bgr.elemSize());
  depth_.assign(depth.data, depth.data + depth.total() * depth.elemSize());
  FillSample(sample_);
  sample_.stamp_s = frame.stamp_s;
  sample_.intrinsics = {frame.intrinsics.fx,
                        frame.intrinsics.fy,
                        frame.intrinsics.cx,
                        frame.intrinsics.cy,
                        static_cast<std::uint32_t>(frame.intrinsics.width),
                        static_cast<std::uint32_t>(frame.intrinsics.height)};
  const Eigen::Vector3d& p_WC = frame.X_WC.translation();
  const Eigen::Quaterniond q_WC(frame.X_WC.rotation());
  sample_.X_WC.translation = {p_WC.x(), p_WC.y(), p_WC.z()};
  sample_.X_WC.rotation_xyzw[0] = q_WC.x();
  sample_.X_WC.rotation_xyzw[1] = q_WC.y();
  sample_.X_WC.rotation_xyzw[2] = q_WC.z();
  sample_.X_WC.rotation_xyzw[3] = q_WC.w();
}

void EncodedFrame::FillSample(cranepick_msg_RgbdFrame& sample) const {
  sample = sample_;
  sample.frame_id = CString(frame_id_);
  sample.colour_encoding = CString(colour_encoding_);
  sample.depth_encoding = CString(depth_encoding_);
  sample.colour = View<dds_sequence_octet>(colour_);
  sample.depth = View<dds_sequence_octet>(depth_);
}

namespace {

/// Drops `image`'s buffer when another cv::Mat shares it or it is a view into a larger one, so
/// that create() allocates a new one instead of writing into data somebody else reads. OpenCV
/// counts the holders atomically (CV_XADD); the count read here can only fall meanwhile (the
/// other holders are copies that let go), so a stale read only costs an allocation.
void ReleaseUnlessOwned(cv::Mat& image) {
  if (image.u != nullptr && (CV_XADD(&image.u->refcount, 0) != 1 || !image.isContinuous())) {
    image.release();
  }
}

}  // namespace

camera::RgbdFrame DecodeFrame(const cranepick_msg_RgbdFrame& sample) {
  camera::RgbdFrame frame;
  DecodeFrameInto(sample, frame);
  return frame;
}

void DecodeFrameInto(const cranepick_msg_RgbdFrame& sample, camera::RgbdFrame& frame) {
  const cranepick_msg_CameraIntrinsics& k = sample.intrinsics;
  if (k.width == 0 || k.height == 0 ||
      static_cast<std::uint64_t>(k.width) * k.height > kMaxPixels) {
    throw camera::FrameError("camera frame: image size " + Describe(k) +
                             " is empty or beyond 16384x16384");
  }
  const std::uint64_t pixels = static_cast<std::uint64_t>(k.width) * k.height;
  const std::string colour_encoding = Text(sample.colour_encoding);
  if (colour_encoding != "bgr8") {
    throw camera::FrameError("camera frame: colour_encoding '" + colour_encoding + "' is not bgr8");
  }
  if (sample.colour._length != pixels * 3) {
    throw camera::FrameError("camera frame: colour has " + std::to_string(sample.colour._length) +
                             " bytes, " + Describe(k) + " bgr8 needs " +
                             std::to_string(pixels * 3));
  }
  const std::string depth_encoding = Text(sample.depth_encoding);
  std::uint64_t depth_bytes_per_pixel = 0;
  if (depth_encoding == "32FC1") {
    depth_bytes_per_pixel = 4;
  } else if (depth_encoding == "16UC1") {
    depth_bytes_per_pixel = 2;
  } else {
    throw camera::FrameError("camera frame: depth_encoding '" + depth_encoding +
                             "' is neither 32FC1 (m) nor 16UC1 (mm)");
  }
  if (sample.depth._length != pixels * depth_bytes_per_pixel) {
    throw camera::FrameError("camera frame: depth has " + std::to_string(sample.depth._length) +
                             " bytes, " + Describe(k) + " " + depth_encoding + " needs " +
                             std::to_string(pixels * depth_bytes_per_pixel));
  }
  const double* q = sample.X_WC.rotation_xyzw;
  const cranepick_msg_Vector3& p = sample.X_WC.translation;
  for (const double v : {p.x, p.y, p.z, q[0], q[1], q[2], q[3]}) {
    if (!std::isfinite(v)) throw camera::FrameError("camera frame: X_WC is not finite");
  }
  const Eigen::Quaterniond q_WC(q[3], q[0], q[1], q[2]);
  if (std::abs(q_WC.norm() - 1.0) > 1e-6) {
    throw camera::FrameError("camera frame: X_WC quaternion has length " +
                             std::to_string(q_WC.norm()) + ", not 1");
  }

  const int width = static_cast<int>(k.width);
  const int height = static_cast<int>(k.height);
  ReleaseUnlessOwned(frame.bgr);
  ReleaseUnlessOwned(frame.depth);
  frame.bgr.create(height, width, CV_8UC3);
  std::memcpy(frame.bgr.data, sample.colour._buffer, sample.colour._length);
  if (depth_bytes_per_pixel == 4) {
    frame.depth.create(height, width, CV_32FC1);
    std::memcpy(frame.depth.data, sample.depth._buffer, sample.depth._length);
  } else {
    const cv::Mat millimetres(height, width, CV_16UC1, sample.depth._buffer);
    millimetres.convertTo(frame.depth, CV_32F, 1e-3);
    frame.depth.setTo(std::numeric_limits<float>::quiet_NaN(), millimetres == 0);
  }
  frame.intrinsics = {k.fx, k.fy, k.cx, k.cy, width, height};
  frame.X_WC = Eigen::Isometry3d::Identity();
  frame.X_WC.linear() = q_WC.normalized().toRotationMatrix();
  frame.X_WC.translation() = Eigen::Vector3d(p.x, p.y, p.z);
  frame.stamp_s = sample.stamp_s;
  frame.frame_id = Text(sample.frame_id);
}

EncodedRequest::EncodedRequest(const DetectRequest& request) {
  sample_.guid = request.guid;
  sample_.seq = request.seq;
  sample_.use_inline_frame = request.frame.has_value();
  if (request.frame) {
    frame_.emplace(*request.frame);
    frame_->FillSample(sample_.frame);
  } else {
    sample_.frame.frame_id = CString(empty_);
    sample_.frame.colour_encoding = CString(empty_);
    sample_.frame.depth_encoding = CString(empty_);
    sample_.frame.X_WC.rotation_xyzw[3] = 1.0;
  }
  if (request.max_candidates < 1) {
    throw std::invalid_argument("DetectRequest: max_candidates " +
                                std::to_string(request.max_candidates) + " < 1");
  }
  if (request.roi.x < 0 || request.roi.y < 0 || request.roi.width < 0 || request.roi.height < 0) {
    throw std::invalid_argument("DetectRequest: roi has a negative coordinate or size");
  }
  sample_.max_candidates = static_cast<std::uint32_t>(request.max_candidates);
  sample_.roi = {static_cast<std::uint32_t>(request.roi.x),
                 static_cast<std::uint32_t>(request.roi.y),
                 static_cast<std::uint32_t>(request.roi.width),
                 static_cast<std::uint32_t>(request.roi.height)};
  sample_.return_masks = request.return_masks;
  sample_.mask_encoding = !request.return_masks ? cranepick_srv_dds__MASK_NONE
                          : request.mask_encoding == MaskEncoding::kPng
                              ? cranepick_srv_dds__MASK_PNG
                              : cranepick_srv_dds__MASK_RLE;
}

DetectRequest DecodeRequest(const cranepick_srv_dds__DetectGrasps_Request_& sample) {
  DetectRequest request;
  request.guid = sample.guid;
  request.seq = sample.seq;
  if (sample.max_candidates < 1 || sample.max_candidates > 1000) {
    throw std::invalid_argument("request: max_candidates " + std::to_string(sample.max_candidates) +
                                " is outside 1…1000");
  }
  request.max_candidates = static_cast<int>(sample.max_candidates);
  const auto int_max = static_cast<std::uint32_t>(std::numeric_limits<int>::max());
  if (sample.roi.x > int_max || sample.roi.y > int_max || sample.roi.width > int_max ||
      sample.roi.height > int_max) {
    throw std::invalid_argument("request: roi coordinates beyond the integer range");
  }
  request.roi = cv::Rect(static_cast<int>(sample.roi.x), static_cast<int>(sample.roi.y),
                         static_cast<int>(sample.roi.width), static_cast<int>(sample.roi.height));
  request.return_masks = sample.return_masks;
  if (sample.return_masks) {
    if (sample.mask_encoding == cranepick_srv_dds__MASK_RLE) {
      request.mask_encoding = MaskEncoding::kRle;
    } else if (sample.mask_encoding == cranepick_srv_dds__MASK_PNG) {
      request.mask_encoding = MaskEncoding::kPng;
    } else {
      throw std::invalid_argument(
          "request: return_masks without a mask encoding (MASK_RLE or "
          "MASK_PNG), got " +
          std::to_string(static_cast<int>(sample.mask_encoding)));
    }
  }
  if (sample.use_inline_frame) request.frame = DecodeFrame(sample.frame);
  return request;
}

EncodedReply::EncodedReply(const DetectReply& reply, MaskEncoding mask_encoding) {
  const auto keep = [this](const std::string& s) { return CString(strings_.emplace_back(s)); };
  sample_.guid = reply.guid;
  sample_.seq = reply.seq;
  switch (reply.status) {
    case DetectStatus::kOk:
      sample_.status = cranepick_srv_dds__DETECT_OK;
      break;
    case DetectStatus::kNoGrasp:
      sample_.status = cranepick_srv_dds__DETECT_NO_GRASP;
      break;
    case DetectStatus::kError:
      sample_.status = cranepick_srv_dds__DETECT_ERROR;
      break;
  }
  sample_.message = keep(reply.message);
  sample_.frame_stamp_s = reply.frame_stamp_s;
  sample_.frame_id = keep(reply.frame_id);
  sample_.model_id = keep(reply.model_id);
  sample_.foreground_fraction = reply.foreground_fraction;
  const detection::Timing& p = reply.timing.pipeline;
  sample_.timing = {reply.timing.queue_ms,
                    reply.timing.frame_ms,
                    p.preprocess_ms,
                    p.trunk_ms,
                    p.proposals_ms,
                    p.grasp_head_ms,
                    p.instance_ms,
                    p.checks_ms,
                    p.total_ms,
                    reply.timing.encode_ms,
                    reply.timing.service_ms};

  candidates_.reserve(reply.candidates.size());
  for (const detection::Candidate& c : reply.candidates) {
    cranepick_srv_dds__GraspCandidate& out = candidates_.emplace_back();
    out.rect = {c.rect.x, c.rect.y, c.rect.w, c.rect.h, c.rect.theta};
    out.score = c.score;
    out.angle_bin = c.angle_bin;
    out.checks = {c.checks.single_piece,      c.checks.landing_zones_free, c.checks.opening_px,
                  c.checks.opening_m,         c.checks.centroid_px.x,      c.checks.centroid_px.y,
                  c.checks.centroid_offset_px};
    out.passed = c.passed;
    out.rejection = keep(c.rejection);
    out.opening_m = c.opening_m;
    out.p_WG = {c.p_WG.x(), c.p_WG.y(), c.p_WG.z()};
    out.yaw_W_rad = c.yaw_W;
    out.diameter_m = c.diameter_m;
    out.p_W_centroid = {c.p_W_centroid.x(), c.p_W_centroid.y(), c.p_W_centroid.z()};
    out.mask.encoding = cranepick_srv_dds__MASK_NONE;
    if (!c.mask.empty()) {
      out.mask.width = static_cast<std::uint32_t>(c.mask.cols);
      out.mask.height = static_cast<std::uint32_t>(c.mask.rows);
      if (mask_encoding == MaskEncoding::kRle) {
        out.mask.encoding = cranepick_srv_dds__MASK_RLE;
        out.mask.rle = View<dds_sequence_unsigned_long>(rles_.emplace_back(EncodeRle(c.mask)));
      } else {
        std::vector<std::uint8_t>& png = pngs_.emplace_back();
        const cv::Mat binary = c.mask != 0;
        if (!cv::imencode(".png", binary, png)) {
          throw std::runtime_error("reply: OpenCV cannot encode a mask as PNG");
        }
        out.mask.encoding = cranepick_srv_dds__MASK_PNG;
        out.mask.png = View<dds_sequence_octet>(png);
      }
    }
  }
  sample_.candidates = View<dds_sequence_cranepick_srv_dds__GraspCandidate>(candidates_);
}

void EncodedReply::SetReplyTiming(double encode_ms, double service_ms) {
  sample_.timing.encode_ms = encode_ms;
  sample_.timing.service_ms = service_ms;
}

DetectReply DecodeReply(const cranepick_srv_dds__DetectGrasps_Response_& sample) {
  DetectReply reply;
  reply.guid = sample.guid;
  reply.seq = sample.seq;
  switch (sample.status) {
    case cranepick_srv_dds__DETECT_OK:
      reply.status = DetectStatus::kOk;
      break;
    case cranepick_srv_dds__DETECT_NO_GRASP:
      reply.status = DetectStatus::kNoGrasp;
      break;
    default:
      reply.status = DetectStatus::kError;
      break;
  }
  reply.message = Text(sample.message);
  reply.frame_stamp_s = sample.frame_stamp_s;
  reply.frame_id = Text(sample.frame_id);
  reply.model_id = Text(sample.model_id);
  reply.foreground_fraction = sample.foreground_fraction;
  const cranepick_srv_dds__Timing& t = sample.timing;
  reply.timing.queue_ms = t.queue_ms;
  reply.timing.frame_ms = t.frame_ms;
  reply.timing.pipeline = {t.preprocess_ms, t.trunk_ms,  t.proposals_ms, t.grasp_head_ms,
                           t.instance_ms,   t.checks_ms, t.pipeline_ms};
  reply.timing.encode_ms = t.encode_ms;
  reply.timing.service_ms = t.service_ms;

  reply.candidates.reserve(sample.candidates._length);
  for (std::uint32_t i = 0; i < sample.candidates._length; ++i) {
    const cranepick_srv_dds__GraspCandidate& in = sample.candidates._buffer[i];
    detection::Candidate& c = reply.candidates.emplace_back();
    c.rect = {in.rect.x_px, in.rect.y_px, in.rect.w_px, in.rect.h_px, in.rect.theta_rad};
    c.score = in.score;
    c.angle_bin = in.angle_bin;
    c.checks.single_piece = in.checks.single_piece;
    c.checks.landing_zones_free = in.checks.landing_zones_free;
    c.checks.opening_px = in.checks.opening_px;
    c.checks.opening_m = in.checks.opening_m;
    c.checks.centroid_px = {in.checks.centroid_x_px, in.checks.centroid_y_px};
    c.checks.centroid_offset_px = in.checks.centroid_offset_px;
    c.passed = in.passed;
    c.rejection = Text(in.rejection);
    c.opening_m = in.opening_m;
    c.p_WG = {in.p_WG.x, in.p_WG.y, in.p_WG.z};
    c.yaw_W = in.yaw_W_rad;
    c.diameter_m = in.diameter_m;
    c.p_W_centroid = {in.p_W_centroid.x, in.p_W_centroid.y, in.p_W_centroid.z};
    const cv::Size size(static_cast<int>(in.mask.width), static_cast<int>(in.mask.height));
    if (in.mask.encoding == cranepick_srv_dds__MASK_RLE) {
      c.mask = DecodeRle(std::vector<std::uint32_t>(in.mask.rle._buffer,
                                                    in.mask.rle._buffer + in.mask.rle._length),
                         size);
    } else if (in.mask.encoding == cranepick_srv_dds__MASK_PNG) {
      const cv::Mat bytes(1, static_cast<int>(in.mask.png._length), CV_8U, in.mask.png._buffer);
      const cv::Mat decoded = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
      if (decoded.size() != size) {
        throw std::invalid_argument("reply: candidate " + std::to_string(i) +
                                    ": PNG mask does not decode to " + std::to_string(size.width) +
                                    "x" + std::to_string(size.height));
      }
      c.mask = decoded != 0;
    }
  }
  return reply;
}

std::vector<std::uint32_t> EncodeRle(const cv::Mat& mask) {
  if (mask.type() != CV_8UC1) throw std::invalid_argument("EncodeRle: mask must be CV_8U");
  std::vector<std::uint32_t> runs;
  bool inside = false;
  std::uint32_t run = 0;
  for (int row = 0; row < mask.rows; ++row) {
    const std::uint8_t* pixels = mask.ptr<std::uint8_t>(row);
    for (int col = 0; col < mask.cols; ++col) {
      if ((pixels[col] != 0) != inside) {
        runs.push_back(run);
        run = 0;
        inside = !inside;
      }
      ++run;
    }
  }
  runs.push_back(run);
  return runs;
}

cv::Mat DecodeRle(const std::vector<std::uint32_t>& runs, cv::Size size) {
  const std::uint64_t total = std::accumulate(runs.begin(), runs.end(), std::uint64_t{0});
  if (size.width < 0 || size.height < 0 ||
      total != static_cast<std::uint64_t>(size.width) * static_cast<std::uint64_t>(size.height)) {
    throw std::invalid_argument("mask runs sum to " + std::to_string(total) + " pixels, not " +
                                std::to_string(size.width) + "x" + std::to_string(size.height));
  }
  cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
  std::uint8_t* pixels = mask.data;
  bool inside = false;
  for (const std::uint32_t run : runs) {
    if (inside) std::memset(pixels, 255, run);
    pixels += run;
    inside = !inside;
  }
  return mask;
}

}  // namespace cranepick::messaging
