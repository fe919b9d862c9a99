// The Cyclone DDS wrappers over loopback, and the bytes that travel: the request and reply start
// with the ROS 2 rmw_cyclonedds layout (CDR encapsulation, guid, seq).

#include "messaging/dds.h"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <optional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "idl/topics.h"
#include "messaging/camera_topic.h"
#include "messaging/detect_client.h"
#include "messaging/messages.h"
#include "tests/messaging/messaging_test_support.h"
#include "tests/test_support.h"

namespace cranepick::messaging {
namespace {

using ::testing::HasSubstr;
using testing::MakeFrame;
using namespace std::chrono_literals;

using Request = cranepick_srv_dds__DetectGrasps_Request_;
using Response = cranepick_srv_dds__DetectGrasps_Response_;

TEST(Dds, TestsTalkOnLoopbackOnly) {
  ASSERT_TRUE(testing::kLoopbackDds);
  const char* uri = std::getenv("CYCLONEDDS_URI");
  ASSERT_NE(uri, nullptr);
  EXPECT_THAT(uri, HasSubstr("deploy/cyclonedds/loopback.xml"));
}

TEST(Dds, ErrorsNameTheCallAndTheReturnCode) {
  try {
    const dds::Participant participant(233);
    ADD_FAILURE() << "domain 233 accepted";
  } catch (const dds::DdsError& e) {
    EXPECT_THAT(e.what(), HasSubstr("dds_create_participant(domain 233)"));
  }
  const dds::Participant participant(testing::kDomainWireLayout);
  try {
    const dds::Topic topic(participant, cranepick_msg_RgbdFrame_desc, "camera*rgbd");
    ADD_FAILURE() << "topic name with '*' accepted";
  } catch (const dds::DdsError& e) {
    EXPECT_THAT(e.what(), HasSubstr("dds_create_topic(camera*rgbd): "));
    EXPECT_THAT(e.what(), HasSubstr(dds_strretcode(e.code())));
    EXPECT_LT(e.code(), 0);
  }
  EXPECT_THROW(dds::Check(DDS_RETCODE_BAD_PARAMETER, "dds_something"), dds::DdsError);
  EXPECT_EQ(dds::Check(3, "dds_something"), 3);
}

TEST(Dds, CameraFramesTravelBetweenParticipants) {
  const dds::Participant camera_side(testing::kDomainCameraRoundTrip);
  const dds::Participant graspd_side(testing::kDomainCameraRoundTrip);
  const CameraPublisher publisher(camera_side);
  const CameraSubscriber subscriber(graspd_side);
  ASSERT_TRUE(publisher.WaitForSubscribers(1, 20s));
  EXPECT_FALSE(subscriber.TakeNewest().has_value());
  const camera::RgbdFrame frame = MakeFrame(640, 480, 5);
  publisher.Publish(frame);
  const std::optional<camera::RgbdFrame> received = subscriber.WaitForFrame(20s);
  ASSERT_TRUE(received.has_value());
  EXPECT_EQ(cv::norm(received->bgr, frame.bgr, cv::NORM_INF), 0.0);
  EXPECT_EQ(received->frame_id, "test-camera");
  EXPECT_DOUBLE_EQ(received->stamp_s, frame.stamp_s);
  EXPECT_TRUE(received->X_WC.isApprox(frame.X_WC, 1e-12));

  // Keep-last 1: of several frames published before a take, the newest is kept.
  for (int i = 0; i < 3; ++i) publisher.Publish(MakeFrame(64, 48, 10 + i));
  std::optional<camera::RgbdFrame> newest;
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] {
        if (auto f = subscriber.TakeNewest()) newest = std::move(f);
        return newest && newest->stamp_s == 1012.0;
      },
      20s));
}

/// The bytes of `value` in little-endian order.
template <typename T>
std::vector<std::uint8_t> LittleEndian(T value) {
  std::vector<std::uint8_t> bytes(sizeof value);
  std::memcpy(bytes.data(), &value, sizeof value);
  return bytes;
}

std::vector<std::uint8_t> Slice(const std::vector<std::uint8_t>& bytes, std::size_t from,
                                std::size_t n) {
  return {bytes.begin() + static_cast<std::ptrdiff_t>(from),
          bytes.begin() + static_cast<std::ptrdiff_t>(from + n)};
}

// rmw_cyclonedds (ROS 2) sends a service request as the CDR encapsulation header, then its
// cdds_request_header_t {uint64_t guid; int64_t seq;} in-band, then the request's fields.
dds_guid_t GuidOf(const dds::Participant& participant) {
  dds_guid_t guid{};
  dds::Check(dds_get_guid(participant.handle(), &guid), "dds_get_guid");
  return guid;
}

// graspd asks before every reply whether the client's reader has matched; the answer is kept
// while the writer's match counts stay the same and must follow every match and unmatch.
TEST(Dds, MatchedParticipantsFollowReadersComingAndGoing) {
  const dds::Participant server(testing::kDomainReplyMatches);
  const dds::Participant client(testing::kDomainReplyMatches);
  const dds::Participant other(testing::kDomainReplyMatches);
  const dds::Topic server_topic(server, cranepick_srv_dds__DetectGrasps_Response__desc,
                                idl::kDetectReplyTopic);
  const dds::Writer<Response> writer(server, server_topic, dds::ReliableQos());
  dds::MatchedParticipants matches(writer);
  EXPECT_FALSE(matches.Contains(GuidOf(client)));

  const dds::Topic client_topic(client, cranepick_srv_dds__DetectGrasps_Response__desc,
                                idl::kDetectReplyTopic);
  std::optional<dds::Reader<Response>> reader;
  reader.emplace(client, client_topic, dds::ReliableQos());
  EXPECT_TRUE(cranepick::testing::WaitFor([&] { return matches.Contains(GuidOf(client)); }, 20s))
      << "the client's reader never counted as matched";
  EXPECT_FALSE(matches.Contains(GuidOf(other))) << "a participant without a reader matched";
  EXPECT_FALSE(matches.Contains(GuidOf(server)));

  // A second client: the cached answer must not hide it.
  const dds::Topic other_topic(other, cranepick_srv_dds__DetectGrasps_Response__desc,
                               idl::kDetectReplyTopic);
  const dds::Reader<Response> other_reader(other, other_topic, dds::ReliableQos());
  EXPECT_TRUE(cranepick::testing::WaitFor([&] { return matches.Contains(GuidOf(other)); }, 20s));
  EXPECT_TRUE(matches.Contains(GuidOf(client)));

  // The first client's reader goes: it no longer counts, the other still does.
  reader.reset();
  EXPECT_TRUE(cranepick::testing::WaitFor([&] { return !matches.Contains(GuidOf(client)); }, 20s))
      << "a deleted reader still counted as matched";
  EXPECT_TRUE(matches.Contains(GuidOf(other)));

  // And comes back.
  reader.emplace(client, client_topic, dds::ReliableQos());
  EXPECT_TRUE(cranepick::testing::WaitFor([&] { return matches.Contains(GuidOf(client)); }, 20s));
}

TEST(Dds, RequestAndReplyStartWithTheRos2RequestHeader) {
  const dds::Participant participant(testing::kDomainWireLayout);
  const dds::Topic request_topic(participant, cranepick_srv_dds__DetectGrasps_Request__desc,
                                 idl::kDetectRequestTopic);
  const dds::Topic reply_topic(participant, cranepick_srv_dds__DetectGrasps_Response__desc,
                               idl::kDetectReplyTopic);
  const dds::Writer<Request> request_writer(participant, request_topic, dds::ReliableQos());
  const dds::Reader<Request> request_reader(participant, request_topic, dds::ReliableQos());
  const dds::Writer<Response> reply_writer(participant, reply_topic, dds::ReliableQos());
  const dds::Reader<Response> reply_reader(participant, reply_topic, dds::ReliableQos());
  ASSERT_TRUE(request_writer.WaitForReaders(1, 20s));
  ASSERT_TRUE(reply_writer.WaitForReaders(1, 20s));

  const std::uint64_t guid = 0x1122334455667788ULL;
  const std::int64_t seq = 0x0102030405060708LL;
  DetectRequest request;
  request.guid = guid;
  request.seq = seq;
  request.max_candidates = 4;
  request_writer.Write(EncodedRequest(request).sample());
  DetectReply reply;
  reply.guid = guid;
  reply.seq = seq;
  reply.status = DetectStatus::kNoGrasp;
  reply_writer.Write(EncodedReply(reply, MaskEncoding::kRle).sample());

  // CDR_LE encapsulation (XCDR1 little-endian, options 0), as rmw_cyclonedds writes it.
  const std::vector<std::uint8_t> header = {0x00, 0x01, 0x00, 0x00};
  for (const bool is_request : {true, false}) {
    SCOPED_TRACE(is_request ? "request" : "reply");
    std::vector<dds::SerializedSample> samples;
    ASSERT_TRUE(cranepick::testing::WaitFor(
        [&] {
          samples = is_request ? request_reader.TakeSerialized() : reply_reader.TakeSerialized();
          return !samples.empty();
        },
        20s));
    ASSERT_EQ(samples.size(), 1u);
    const std::vector<std::uint8_t>& bytes = samples[0].bytes;
    ASSERT_GE(bytes.size(), 24u);
    EXPECT_EQ(Slice(bytes, 0, 4), header);
    EXPECT_EQ(Slice(bytes, 4, 8), LittleEndian(guid));
    EXPECT_EQ(Slice(bytes, 12, 8), LittleEndian(seq));
    if (is_request) {
      EXPECT_EQ(bytes[20], 0x00) << "use_inline_frame right after the header";
    } else {
      EXPECT_EQ(Slice(bytes, 20, 4), LittleEndian(static_cast<std::uint32_t>(1)))
          << "status DETECT_NO_GRASP right after the header";
    }
  }
}

TEST(Dds, RepliesWithMasksTravelOverDds) {
  const dds::Participant server(testing::kDomainReplyRoundTrip);
  const dds::Participant client(testing::kDomainReplyRoundTrip);
  const dds::Topic server_topic(server, cranepick_srv_dds__DetectGrasps_Response__desc,
                                idl::kDetectReplyTopic);
  const dds::Topic client_topic(client, cranepick_srv_dds__DetectGrasps_Response__desc,
                                idl::kDetectReplyTopic);
  const dds::Writer<Response> writer(server, server_topic, dds::ReliableQos());
  const dds::Reader<Response> reader(client, client_topic, dds::ReliableQos());
  ASSERT_TRUE(writer.WaitForReaders(1, 20s));
  ASSERT_TRUE(reader.WaitForWriters(1, 20s));

  DetectReply reply;
  reply.guid = 99;
  reply.seq = 5;
  reply.status = DetectStatus::kOk;
  reply.model_id = "default";
  detection::Candidate candidate;
  candidate.score = 0.75;
  candidate.passed = true;
  candidate.mask = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
  cv::rectangle(candidate.mask, cv::Rect(100, 200, 50, 20), cv::Scalar(255), -1);
  reply.candidates = {candidate, candidate};
  writer.Write(EncodedReply(reply, MaskEncoding::kPng).sample());

  std::optional<DetectReply> received;
  ASSERT_TRUE(cranepick::testing::WaitFor(
      [&] {
        reader.TakeEach([&](const Response& sample, const dds_sample_info_t& info) {
          EXPECT_TRUE(info.valid_data);
          received = DecodeReply(sample);
        });
        return received.has_value();
      },
      20s));
  EXPECT_EQ(received->guid, 99u);
  EXPECT_EQ(received->model_id, "default");
  ASSERT_EQ(received->candidates.size(), 2u);
  EXPECT_EQ(cv::countNonZero(received->candidates[1].mask), 50 * 20);
  EXPECT_EQ(received->candidates[1].mask.at<std::uint8_t>(210, 120), 255);
}

TEST(Dds, DetectClientWithoutGraspdTimesOutNamingDomainAndTopic) {
  const dds::Participant participant(testing::kDomainMatchTimeout);
  DetectClient client(participant);
  EXPECT_NE(client.guid(), 0u);
  try {
    client.Detect(DetectRequest{}, 300ms);
    ADD_FAILURE() << "a reply without graspd";
  } catch (const DetectTimeout& e) {
    EXPECT_THAT(e.what(), HasSubstr("no graspd in DDS domain 203 within 300 ms"));
    EXPECT_THAT(e.what(), HasSubstr("rq/detect_graspsRequest"));
  }
}

}  // namespace
}  // namespace cranepick::messaging
