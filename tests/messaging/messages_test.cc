// The detection service's messages: frames, requests and replies through their C samples, masks
// as run lengths and PNG, and the errors that name a bad frame.

#include "messaging/messages.h"

#include <cmath>
#include <cstring>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/messaging/messaging_test_support.h"

namespace cranepick::messaging {
namespace {

using ::testing::HasSubstr;
using testing::MakeFrame;

TEST(Messages, FrameRoundTripKeepsPixelsDepthIntrinsicsAndPose) {
  const camera::RgbdFrame frame = MakeFrame(64, 48, 7);
  const EncodedFrame encoded(frame);
  EXPECT_STREQ(encoded.sample().colour_encoding, "bgr8");
  EXPECT_STREQ(encoded.sample().depth_encoding, "32FC1");
  const camera::RgbdFrame back = DecodeFrame(encoded.sample());
  EXPECT_EQ(cv::norm(back.bgr, frame.bgr, cv::NORM_INF), 0.0);
  ASSERT_EQ(back.depth.type(), CV_32FC1);
  for (int r = 0; r < frame.depth.rows; ++r) {
    for (int c = 0; c < frame.depth.cols; ++c) {
      const float a = frame.depth.at<float>(r, c);
      const float b = back.depth.at<float>(r, c);
      if (std::isnan(a)) {
        EXPECT_TRUE(std::isnan(b));
      } else {
        EXPECT_EQ(a, b);
      }
    }
  }
  EXPECT_EQ(back.intrinsics.width, 64);
  EXPECT_EQ(back.intrinsics.height, 48);
  EXPECT_DOUBLE_EQ(back.intrinsics.fx, frame.intrinsics.fx);
  EXPECT_DOUBLE_EQ(back.intrinsics.cy, frame.intrinsics.cy);
  EXPECT_TRUE(back.X_WC.isApprox(frame.X_WC, 1e-12));
  EXPECT_DOUBLE_EQ(back.stamp_s, frame.stamp_s);
  EXPECT_EQ(back.frame_id, frame.frame_id);
}

TEST(Messages, MillimetreDepthDecodesToMetresWithNanForZero) {
  const camera::RgbdFrame frame = MakeFrame(4, 2, 1);
  const EncodedFrame encoded(frame);
  cranepick_msg_RgbdFrame sample = encoded.sample();
  std::vector<std::uint16_t> mm = {1700, 0, 1, 65535, 1234, 0, 2, 3};
  sample.depth_encoding = const_cast<char*>("16UC1");
  sample.depth._buffer = reinterpret_cast<std::uint8_t*>(mm.data());
  sample.depth._length = static_cast<std::uint32_t>(mm.size() * 2);
  const camera::RgbdFrame back = DecodeFrame(sample);
  EXPECT_FLOAT_EQ(back.depth.at<float>(0, 0), 1.7f);
  EXPECT_TRUE(std::isnan(back.depth.at<float>(0, 1)));
  EXPECT_FLOAT_EQ(back.depth.at<float>(0, 3), 65.535f);
  EXPECT_TRUE(std::isnan(back.depth.at<float>(1, 1)));
}

TEST(Messages, DecodingIntoAFrameReusesItsBuffersOnlyWhenNobodyElseHoldsThem) {
  const EncodedFrame first(MakeFrame(16, 12, 1));
  const camera::RgbdFrame second_frame = MakeFrame(16, 12, 2);
  const EncodedFrame second(second_frame);
  camera::RgbdFrame into;
  DecodeFrameInto(first.sample(), into);
  const uchar* const colour = into.bgr.data;
  const uchar* const depth = into.depth.data;

  // Nobody else holds them: the next frame lands in the same buffers.
  DecodeFrameInto(second.sample(), into);
  EXPECT_EQ(into.bgr.data, colour);
  EXPECT_EQ(into.depth.data, depth);
  EXPECT_EQ(cv::norm(into.bgr, second_frame.bgr, cv::NORM_INF), 0.0);
  EXPECT_DOUBLE_EQ(into.stamp_s, second_frame.stamp_s);

  // A reader (graspd's worker) still holds them: they are left to it, untouched.
  const camera::RgbdFrame held = into;
  const cv::Mat held_bgr = held.bgr.clone();
  DecodeFrameInto(first.sample(), into);
  EXPECT_NE(into.bgr.data, held.bgr.data);
  EXPECT_NE(into.depth.data, held.depth.data);
  EXPECT_EQ(cv::norm(held.bgr, held_bgr, cv::NORM_INF), 0.0) << "the held frame was overwritten";
  EXPECT_EQ(cv::norm(into.bgr, MakeFrame(16, 12, 1).bgr, cv::NORM_INF), 0.0);

  // A view into a larger image is not written through either, nor is a frame of another size.
  cv::Mat larger(24, 32, CV_8UC3, cv::Scalar(9, 9, 9));
  into.bgr = larger(cv::Rect(0, 0, 16, 12));
  DecodeFrameInto(second.sample(), into);
  EXPECT_EQ(cv::countNonZero(larger.reshape(1) != 9), 0);
  const EncodedFrame small(MakeFrame(8, 6, 3));
  DecodeFrameInto(small.sample(), into);
  EXPECT_EQ(into.bgr.size(), cv::Size(8, 6));

  // A bad sample leaves the frame as it was.
  cranepick_msg_RgbdFrame bad = second.sample();
  bad.colour._length -= 3;
  EXPECT_THROW(DecodeFrameInto(bad, into), camera::FrameError);
  EXPECT_EQ(into.bgr.size(), cv::Size(8, 6));
}

TEST(Messages, BadFramesNameTheProblem) {
  const camera::RgbdFrame frame = MakeFrame(8, 6, 2);
  const EncodedFrame encoded(frame);
  const auto error = [](const cranepick_msg_RgbdFrame& sample) {
    try {
      DecodeFrame(sample);
    } catch (const camera::FrameError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  cranepick_msg_RgbdFrame s = encoded.sample();
  s.colour_encoding = const_cast<char*>("rgb8");
  EXPECT_THAT(error(s), HasSubstr("colour_encoding 'rgb8' is not bgr8"));
  s = encoded.sample();
  s.depth_encoding = const_cast<char*>("mono16");
  EXPECT_THAT(error(s), HasSubstr("depth_encoding 'mono16'"));
  s = encoded.sample();
  s.colour._length -= 3;
  EXPECT_THAT(error(s), HasSubstr("colour has 141 bytes, 8x6 bgr8 needs 144"));
  s = encoded.sample();
  s.intrinsics.width = 9;
  EXPECT_THAT(error(s), HasSubstr("9x6"));
  s = encoded.sample();
  s.depth._length = 10;
  EXPECT_THAT(error(s), HasSubstr("depth has 10 bytes"));
  s = encoded.sample();
  s.intrinsics.width = 0;
  EXPECT_THAT(error(s), HasSubstr("image size 0x6"));
  s = encoded.sample();
  s.X_WC.rotation_xyzw[3] = 2.0;
  EXPECT_THAT(error(s), HasSubstr("quaternion has length"));
  s = encoded.sample();
  s.X_WC.translation.x = std::numeric_limits<double>::infinity();
  EXPECT_THAT(error(s), HasSubstr("X_WC is not finite"));

  camera::RgbdFrame wrong = frame;
  wrong.depth = cv::Mat(6, 8, CV_16UC1, cv::Scalar(1));
  EXPECT_THROW(EncodedFrame{wrong}, camera::FrameError);
  wrong = frame;
  wrong.intrinsics.width = 10;
  EXPECT_THROW(EncodedFrame{wrong}, camera::FrameError);
}

TEST(Messages, RequestRoundTripWithAndWithoutInlineFrame) {
  DetectRequest request;
  request.guid = 0x0123456789abcdefULL;
  request.seq = 42;
  request.max_candidates = 3;
  request.roi = cv::Rect(10, 20, 30, 40);
  request.return_masks = true;
  request.mask_encoding = MaskEncoding::kPng;
  {
    const EncodedRequest encoded(request);
    EXPECT_FALSE(encoded.sample().use_inline_frame);
    const DetectRequest back = DecodeRequest(encoded.sample());
    EXPECT_EQ(back.guid, request.guid);
    EXPECT_EQ(back.seq, 42);
    EXPECT_FALSE(back.frame.has_value());
    EXPECT_EQ(back.max_candidates, 3);
    EXPECT_EQ(back.roi, request.roi);
    EXPECT_TRUE(back.return_masks);
    EXPECT_EQ(back.mask_encoding, MaskEncoding::kPng);
  }
  request.frame = MakeFrame(16, 12, 3);
  const EncodedRequest encoded(request);
  EXPECT_TRUE(encoded.sample().use_inline_frame);
  const DetectRequest back = DecodeRequest(encoded.sample());
  ASSERT_TRUE(back.frame.has_value());
  EXPECT_EQ(cv::norm(back.frame->bgr, request.frame->bgr, cv::NORM_INF), 0.0);
}

TEST(Messages, BadRequestsNameTheField) {
  DetectRequest request;
  request.max_candidates = 0;
  EXPECT_THROW(EncodedRequest{request}, std::invalid_argument);
  request.max_candidates = 1;
  const EncodedRequest encoded(request);
  cranepick_srv_dds__DetectGrasps_Request_ sample = encoded.sample();
  sample.max_candidates = 0;
  try {
    DecodeRequest(sample);
    ADD_FAILURE() << "max_candidates 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("max_candidates 0"));
  }
  sample = encoded.sample();
  sample.return_masks = true;
  sample.mask_encoding = cranepick_srv_dds__MASK_NONE;
  EXPECT_THROW(DecodeRequest(sample), std::invalid_argument);
}

detection::Candidate MakeCandidate(int i, cv::Size size) {
  detection::Candidate c;
  c.rect = {10.0 + i, 20.5, 30.0, 12.0, 0.1 * i};
  c.score = 0.9 - 0.1 * i;
  c.angle_bin = i;
  c.checks.single_piece = i % 2 == 0;
  c.checks.landing_zones_free = true;
  c.checks.opening_px = 31.5;
  c.checks.opening_m = 0.095;
  c.checks.centroid_px = {11.0, 22.0};
  c.checks.centroid_offset_px = 2.5;
  c.passed = i % 2 == 0;
  c.rejection = c.passed ? "" : "mask in 2 pieces";
  c.p_WG = {1.2, -0.1 * i, 0.05};
  c.yaw_W = 0.3;
  c.diameter_m = 0.06;
  c.opening_m = 0.095;
  c.p_W_centroid = {1.21, -0.1, 0.04};
  c.mask = cv::Mat(size, CV_8UC1, cv::Scalar(0));
  cv::circle(c.mask, {5 + 3 * i, 6}, 4, cv::Scalar(255), -1);
  return c;
}

TEST(Messages, ReplyRoundTripWithMasksAsRunLengthsAndPng) {
  for (const MaskEncoding encoding : {MaskEncoding::kRle, MaskEncoding::kPng}) {
    DetectReply reply;
    reply.guid = 7;
    reply.seq = -3;
    reply.status = DetectStatus::kOk;
    reply.message = "2 candidates";
    reply.frame_stamp_s = 12.5;
    reply.frame_id = "zed-ceiling";
    reply.model_id = "default";
    reply.foreground_fraction = 0.25;
    reply.timing.queue_ms = 1.0;
    reply.timing.pipeline.trunk_ms = 100.0;
    reply.timing.pipeline.total_ms = 150.0;
    reply.timing.service_ms = 160.0;
    for (int i = 0; i < 3; ++i) reply.candidates.push_back(MakeCandidate(i, {32, 16}));
    const EncodedReply encoded(reply, encoding);
    const DetectReply back = DecodeReply(encoded.sample());
    EXPECT_EQ(back.guid, 7u);
    EXPECT_EQ(back.seq, -3);
    EXPECT_EQ(back.status, DetectStatus::kOk);
    EXPECT_EQ(back.message, "2 candidates");
    EXPECT_EQ(back.frame_id, "zed-ceiling");
    EXPECT_EQ(back.model_id, "default");
    EXPECT_DOUBLE_EQ(back.timing.pipeline.trunk_ms, 100.0);
    EXPECT_DOUBLE_EQ(back.timing.pipeline.total_ms, 150.0);
    EXPECT_DOUBLE_EQ(back.timing.service_ms, 160.0);
    ASSERT_EQ(back.candidates.size(), 3u);
    for (int i = 0; i < 3; ++i) {
      const detection::Candidate& a = reply.candidates[static_cast<std::size_t>(i)];
      const detection::Candidate& b = back.candidates[static_cast<std::size_t>(i)];
      EXPECT_DOUBLE_EQ(b.rect.x, a.rect.x);
      EXPECT_DOUBLE_EQ(b.rect.theta, a.rect.theta);
      EXPECT_DOUBLE_EQ(b.score, a.score);
      EXPECT_EQ(b.angle_bin, a.angle_bin);
      EXPECT_EQ(b.checks.single_piece, a.checks.single_piece);
      EXPECT_DOUBLE_EQ(b.checks.centroid_px.y, a.checks.centroid_px.y);
      EXPECT_EQ(b.passed, a.passed);
      EXPECT_EQ(b.rejection, a.rejection);
      EXPECT_TRUE(b.p_WG.isApprox(a.p_WG));
      EXPECT_DOUBLE_EQ(b.diameter_m, a.diameter_m);
      ASSERT_EQ(b.mask.size(), a.mask.size());
      EXPECT_EQ(cv::norm(b.mask, a.mask, cv::NORM_INF), 0.0);
    }
    ASSERT_NE(back.BestPassed(), nullptr);
    EXPECT_EQ(back.BestPassed()->angle_bin, 0);
  }
}

TEST(Messages, RunLengthsStartWithBackgroundAndCoverEveryPixel) {
  cv::Mat mask(2, 3, CV_8UC1, cv::Scalar(0));
  mask.at<std::uint8_t>(0, 0) = 255;
  mask.at<std::uint8_t>(1, 1) = 1;
  mask.at<std::uint8_t>(1, 2) = 255;
  EXPECT_EQ(EncodeRle(mask), (std::vector<std::uint32_t>{0, 1, 3, 2}));
  const cv::Mat back = DecodeRle(EncodeRle(mask), mask.size());
  EXPECT_EQ(cv::norm(back, mask != 0, cv::NORM_INF), 0.0);
  EXPECT_EQ(EncodeRle(cv::Mat(2, 2, CV_8UC1, cv::Scalar(0))), (std::vector<std::uint32_t>{4}));
  EXPECT_THROW(DecodeRle({1, 2}, {2, 2}), std::invalid_argument);
}

}  // namespace
}  // namespace cranepick::messaging
