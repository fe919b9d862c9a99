#pragma once

/// @file
/// The crane PLC's register map (plc/REGISTERS.md is the human-readable version): what the
/// client writes, what the PLC reports, and their encoding in 16-bit registers.
///
/// Floats are IEEE-754 binary32 over two registers, high word first at the lower address
/// ("ABCD" order, libmodbus's modbus_get_float_abcd). Joint units are SI: rad or m.

#include <array>
#include <cstdint>
#include <span>
#include <string_view>

#include "common/crane_axes.h"

namespace cranepick::plc {

/// The PLC's axes: the crane's five joints and the grapple (common/crane_axes.h).
using Axis = CraneAxis;
inline constexpr int kNumAxes = kNumCraneAxes;
inline std::string_view AxisName(int axis) { return CraneAxisName(axis); }

using AxisValues = std::array<double, kNumAxes>;

namespace reg {

// Holding registers (fc 3 read, fc 16 / 23 write).
inline constexpr std::uint16_t kControl = 0;
inline constexpr std::uint16_t kHeartbeat = 1;
inline constexpr std::uint16_t kSetpoints = 2;                             ///< kNumAxes floats
inline constexpr std::uint16_t kCommandCount = kSetpoints + 2 * kNumAxes;  // 14
/// Read-only mirror of the input-register block in the holding table, so that one fc 23
/// transaction can write the command and read the feedback.
inline constexpr std::uint16_t kFeedbackMirror = 100;

// Input registers (fc 4), and holding registers from kFeedbackMirror on.
inline constexpr std::uint16_t kStatus = 0;
inline constexpr std::uint16_t kScanCounter = 1;  ///< uint32, high word first
inline constexpr std::uint16_t kHeartbeatEcho = 3;
inline constexpr std::uint16_t kFaultAxis = 4;        ///< axis of the last limit fault, 0xffff none
inline constexpr std::uint16_t kMeasuredJoint = 8;    ///< kNumAxes floats, joint units
inline constexpr std::uint16_t kMeasuredSensor = 20;  ///< kNumAxes floats, sensor units
inline constexpr std::uint16_t kValveOpening = 32;    ///< kNumAxes floats in [−1, 1]
inline constexpr std::uint16_t kReference = 44;       ///< kNumAxes floats: the ramped q_ref
inline constexpr std::uint16_t kFeedbackCount = 56;

}  // namespace reg

/// Control-word bits.
namespace control {
inline constexpr std::uint16_t kEnable = 1u << 0;
inline constexpr std::uint16_t kReset = 1u << 1;  ///< clears latched faults on its rising edge
inline constexpr std::uint16_t kStop = 1u << 2;   ///< hold: valves closed, reference frozen
}  // namespace control

/// Status-word bits.
namespace status {
inline constexpr std::uint16_t kEnabled = 1u << 0;
inline constexpr std::uint16_t kWatchdogTripped = 1u << 1;
inline constexpr std::uint16_t kLimitFault = 1u << 2;
inline constexpr std::uint16_t kEmergencyStop = 1u << 3;
inline constexpr std::uint16_t kStopped = 1u << 4;
inline constexpr std::uint16_t kAllInPosition = 1u << 5;
/// Bit of axis i's in-position flag.
constexpr std::uint16_t InPosition(int axis) {
  return static_cast<std::uint16_t>(1u << (8 + axis));
}
inline constexpr std::uint16_t kFaults = kWatchdogTripped | kLimitFault | kEmergencyStop;
}  // namespace status

/// What the client writes each cycle.
struct Command {
  std::uint16_t control = 0;
  std::uint16_t heartbeat = 0;
  AxisValues setpoints{};
};

/// What the PLC reports.
struct Feedback {
  std::uint16_t status = 0;
  std::uint32_t scan_counter = 0;
  std::uint16_t heartbeat_echo = 0;
  std::uint16_t fault_axis = 0xffff;
  AxisValues joint{};
  AxisValues sensor{};
  AxisValues valve{};
  AxisValues reference{};
};

using CommandRegisters = std::array<std::uint16_t, reg::kCommandCount>;
using FeedbackRegisters = std::array<std::uint16_t, reg::kFeedbackCount>;

void PutFloat(std::span<std::uint16_t> registers, std::size_t at, float value);
float GetFloat(std::span<const std::uint16_t> registers, std::size_t at);

CommandRegisters EncodeCommand(const Command& command);
Command DecodeCommand(std::span<const std::uint16_t> registers);
FeedbackRegisters EncodeFeedback(const Feedback& feedback);
Feedback DecodeFeedback(std::span<const std::uint16_t> registers);

}  // namespace cranepick::plc
