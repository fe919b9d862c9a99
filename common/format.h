#pragma once

/// @file
/// Small text formatting shared by the tools that print figures and write reports.

#include <array>
#include <cstdio>
#include <string>

namespace cranepick {

/// `value` with `decimals` digits after the point ("%.*f").
inline std::string Fixed(double value, int decimals) {
  std::array<char, 64> text{};
  std::snprintf(text.data(), text.size(), "%.*f", decimals, value);
  return text.data();
}

}  // namespace cranepick
