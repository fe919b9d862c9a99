#pragma once

// What the crane-view tests share: the view settings of the shipped crane and cell.

#include "common/config.h"
#include "kinematics/crane_model.h"
#include "kinematics/waypoints.h"
#include "tests/test_support.h"
#include "view/view_model.h"

namespace cranepick::view::testing {

/// The shipped crane (deploy/config/crane.yaml) and cell (sequencer.yaml's `cell`).
inline ViewSettings ShippedSettings() {
  ViewSettings s;
  s.crane = kinematics::LoadCraneModel(cranepick::testing::RepoFile("deploy/config/crane.yaml"));
  s.cell = kinematics::ParseCellLayout(
      ConfigNode::LoadFile(cranepick::testing::RepoFile("deploy/config/sequencer.yaml"))
          .Child("cell"));
  return s;
}

}  // namespace cranepick::view::testing
