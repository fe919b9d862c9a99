#include "plc/registers.h"

#include <bit>
#include <stdexcept>
#include <string>

namespace cranepick::plc {

namespace {

void PutAxes(std::span<std::uint16_t> registers, std::size_t at, const AxisValues& values) {
  for (std::size_t i = 0; i < kNumAxes; ++i) {
    PutFloat(registers, at + 2 * i, static_cast<float>(values[i]));
  }
}

AxisValues GetAxes(std::span<const std::uint16_t> registers, std::size_t at) {
  AxisValues values{};
  for (std::size_t i = 0; i < kNumAxes; ++i) values[i] = GetFloat(registers, at + 2 * i);
  return values;
}

void CheckSize(std::span<const std::uint16_t> registers, std::size_t size, const char* what) {
  if (registers.size() < size) {
    throw std::invalid_argument(std::string(what) + " needs " + std::to_string(size) +
                                " registers, got " + std::to_string(registers.size()));
  }
}

}  // namespace

void PutFloat(std::span<std::uint16_t> registers, std::size_t at, float value) {
  const auto bits = std::bit_cast<std::uint32_t>(value);
  registers[at] = static_cast<std::uint16_t>(bits >> 16);
  registers[at + 1] = static_cast<std::uint16_t>(bits & 0xffff);
}

float GetFloat(std::span<const std::uint16_t> registers, std::size_t at) {
  const std::uint32_t bits = (static_cast<std::uint32_t>(registers[at]) << 16) | registers[at + 1];
  return std::bit_cast<float>(bits);
}

CommandRegisters EncodeCommand(const Command& command) {
  CommandRegisters registers{};
  registers[reg::kControl] = command.control;
  registers[reg::kHeartbeat] = command.heartbeat;
  PutAxes(registers, reg::kSetpoints, command.setpoints);
  return registers;
}

Command DecodeCommand(std::span<const std::uint16_t> registers) {
  CheckSize(registers, reg::kCommandCount, "a command");
  Command command;
  command.control = registers[reg::kControl];
  command.heartbeat = registers[reg::kHeartbeat];
  command.setpoints = GetAxes(registers, reg::kSetpoints);
  return command;
}

FeedbackRegisters EncodeFeedback(const Feedback& feedback) {
  FeedbackRegisters registers{};
  registers[reg::kStatus] = feedback.status;
  registers[reg::kScanCounter] = static_cast<std::uint16_t>(feedback.scan_counter >> 16);
  registers[reg::kScanCounter + 1] = static_cast<std::uint16_t>(feedback.scan_counter & 0xffff);
  registers[reg::kHeartbeatEcho] = feedback.heartbeat_echo;
  registers[reg::kFaultAxis] = feedback.fault_axis;
  PutAxes(registers, reg::kMeasuredJoint, feedback.joint);
  PutAxes(registers, reg::kMeasuredSensor, feedback.sensor);
  PutAxes(registers, reg::kValveOpening, feedback.valve);
  PutAxes(registers, reg::kReference, feedback.reference);
  return registers;
}

Feedback DecodeFeedback(std::span<const std::uint16_t> registers) {
  CheckSize(registers, reg::kFeedbackCount, "feedback");
  Feedback feedback;
  feedback.status = registers[reg::kStatus];
  feedback.scan_counter = (static_cast<std::uint32_t>(registers[reg::kScanCounter]) << 16) |
                          registers[reg::kScanCounter + 1];
  feedback.heartbeat_echo = registers[reg::kHeartbeatEcho];
  feedback.fault_axis = registers[reg::kFaultAxis];
  feedback.joint = GetAxes(registers, reg::kMeasuredJoint);
  feedback.sensor = GetAxes(registers, reg::kMeasuredSensor);
  feedback.valve = GetAxes(registers, reg::kValveOpening);
  feedback.reference = GetAxes(registers, reg::kReference);
  return feedback;
}

}  // namespace cranepick::plc
