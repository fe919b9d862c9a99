#pragma once

/// @file
/// The crane's axes, defined once: the five actuated joints (kinematics::Joint, JointVector) and,
/// after them, the grapple (plc::Axis, the PLC's registers). Both names are this one enum, so an
/// index means the same axis on either side, and each axis has one name in configs and logs.

#include <array>
#include <stdexcept>
#include <string>
#include <string_view>

namespace cranepick {

enum class CraneAxis : int { kSlew, kBoom, kJib, kTelescope, kRotator, kGrapple };

/// The actuated joints: kSlew ... kRotator.
inline constexpr int kNumCraneJoints = 5;
/// The joints and the grapple.
inline constexpr int kNumCraneAxes = 6;

/// Each axis's config key and display name, in CraneAxis order.
inline constexpr std::array<std::string_view, kNumCraneAxes> kCraneAxisNames = {
    "slew", "boom", "jib", "telescope", "rotator", "grapple"};

/// The name of axis `index`; throws std::out_of_range naming the index when there is no such
/// axis.
inline std::string_view CraneAxisName(int index) {
  if (index < 0 || index >= kNumCraneAxes) {
    throw std::out_of_range("no crane axis " + std::to_string(index));
  }
  return kCraneAxisNames[static_cast<std::size_t>(index)];
}

}  // namespace cranepick
