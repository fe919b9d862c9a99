#pragma once

/// @file
/// A run's result as JSON (crane-sequencer --report) and as one summary line.

#include <string>

#include <nlohmann/json.hpp>

#include "sequencer/sequencer.h"

namespace cranepick::sequencer {

/// Every field of the result: end reason and detail, detections with skipped candidates,
/// attempts with the commanded grasp, the safe stop. SI units, as in the code.
nlohmann::json ToJson(const RunResult& result, const std::string& run_id);

/// "end=no_grasp attempts=3 completed=3 detections=4": the line crane-sequencer ends with
/// (after its program name), followed by ` detail="..."`.
std::string SummaryLine(const RunResult& result);

}  // namespace cranepick::sequencer
