#include "plc/registers.h"

#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace cranepick::plc {
namespace {

TEST(Registers, FloatsAreHighWordFirst) {
  std::array<std::uint16_t, 2> r{};
  PutFloat(r, 0, 1.0f);  // 0x3F800000
  EXPECT_EQ(r[0], 0x3F80);
  EXPECT_EQ(r[1], 0x0000);
  PutFloat(r, 0, -2.5f);  // 0xC0200000
  EXPECT_EQ(r[0], 0xC020);
  EXPECT_EQ(GetFloat(r, 0), -2.5f);
}

TEST(Registers, CommandAndFeedbackRoundTrip) {
  Command command;
  command.control = control::kEnable | control::kReset;
  command.heartbeat = 4242;
  command.setpoints = {0.5, -0.25, 1.0, 0.125, -3.0, 0.0625};
  const CommandRegisters cr = EncodeCommand(command);
  EXPECT_EQ(cr[reg::kHeartbeat], 4242);
  const Command back = DecodeCommand(cr);
  EXPECT_EQ(back.control, command.control);
  EXPECT_EQ(back.setpoints, command.setpoints);  // exactly representable in float32

  Feedback feedback;
  feedback.status = status::kEnabled | status::InPosition(3);
  feedback.scan_counter = 0x12345678;
  feedback.heartbeat_echo = 7;
  feedback.fault_axis = 2;
  feedback.joint = {1, 2, 3, 4, 5, 6};
  feedback.sensor = {-1, -2, -3, -4, -5, -6};
  feedback.valve = {0.5, -0.5, 0, 1, -1, 0.25};
  feedback.reference = {0.25, 0.5, 0.75, 1, 1.25, 1.5};
  const FeedbackRegisters fr = EncodeFeedback(feedback);
  EXPECT_EQ(fr[reg::kScanCounter], 0x1234);
  EXPECT_EQ(fr[reg::kScanCounter + 1], 0x5678);
  const Feedback f = DecodeFeedback(fr);
  EXPECT_EQ(f.status, feedback.status);
  EXPECT_EQ(f.scan_counter, feedback.scan_counter);
  EXPECT_EQ(f.fault_axis, 2);
  EXPECT_EQ(f.joint, feedback.joint);
  EXPECT_EQ(f.sensor, feedback.sensor);
  EXPECT_EQ(f.valve, feedback.valve);
  EXPECT_EQ(f.reference, feedback.reference);
}

TEST(Registers, ShortBlocksAreRefused) {
  const std::vector<std::uint16_t> few(5);
  EXPECT_THROW(DecodeCommand(few), std::invalid_argument);
  EXPECT_THROW(DecodeFeedback(few), std::invalid_argument);
}

}  // namespace
}  // namespace cranepick::plc
