#pragma once

#include <string>

#include "kinematics/crane_model.h"
#include "tests/test_support.h"

namespace cranepick::kinematics::testing {

/// The shipped default crane.
inline CraneModel DefaultCrane() {
  return LoadCraneModel(cranepick::testing::RepoFile("deploy/config/crane.yaml"));
}

/// The default crane.yaml text with `from` replaced by `to` (exactly once).
inline std::string EditedCraneYaml(const std::string& from, const std::string& to) {
  std::string text =
      cranepick::testing::ReadFile(cranepick::testing::RepoFile("deploy/config/crane.yaml"));
  const auto at = text.find(from);
  if (at == std::string::npos || text.find(from, at + 1) != std::string::npos) {
    throw std::runtime_error("crane.yaml does not contain '" + from + "' exactly once");
  }
  return text.replace(at, from.size(), to);
}

}  // namespace cranepick::kinematics::testing
