#include "sequencer/report.h"

#include <algorithm>

namespace cranepick::sequencer {

namespace {

nlohmann::json Vector(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json Grasp(const DetectedGrasp& g) {
  return {{"p_WG_m", Vector(g.grasp.p_WG)},
          {"yaw_rad", g.grasp.yaw},
          {"opening_m", g.grasp.opening},
          {"p_W_centroid_m", Vector(g.grasp.p_W_centroid)},
          {"score", g.score},
          {"diameter_m", g.diameter},
          {"passed", g.passed},
          {"rejection", g.rejection}};
}

nlohmann::json SafeStop(const SafeStopRecord& s) {
  return {{"failure", std::string(MotionFailureName(s.failure))},
          {"reason", s.reason},
          {"segment", s.segment},
          {"held_at", s.held_at},
          {"raised", s.raised},
          {"at_safe_height", s.at_safe_height},
          {"raise_note", s.raise_note}};
}

}  // namespace

nlohmann::json ToJson(const RunResult& result, const std::string& run_id) {
  nlohmann::json out;
  out["run_id"] = run_id;
  out["end"] = std::string(EndReasonName(result.reason));
  out["detail"] = result.detail;
  out["detections"] = nlohmann::json::array();
  for (const DetectionRecord& d : result.detections) {
    nlohmann::json skipped = nlohmann::json::array();
    for (const SkippedCandidate& s : d.skipped) {
      skipped.push_back({{"index", s.index}, {"reason", s.reason}});
    }
    out["detections"].push_back({{"status", std::string(DetectionStatusName(d.status))},
                                 {"candidates", d.candidates},
                                 {"requests", d.requests},
                                 {"message", d.message},
                                 {"chosen", d.chosen},
                                 {"skipped", skipped}});
  }
  out["attempts"] = nlohmann::json::array();
  for (const AttemptRecord& a : result.attempts) {
    out["attempts"].push_back({{"number", a.number},
                               {"detection", a.detection},
                               {"candidate_index", a.candidate_index},
                               {"grasp", Grasp(a.candidate)},
                               {"commanded_p_WG_m", Vector(a.commanded.p_WG)},
                               {"completed", a.completed},
                               {"last_segment", a.last_segment},
                               {"resumes", a.resumes},
                               {"abandoned", a.abandoned},
                               {"held_opening_m", a.held_opening},
                               {"seconds", a.seconds}});
  }
  out["safe_stop"] = result.safe_stop ? SafeStop(*result.safe_stop) : nlohmann::json(nullptr);
  out["resumed_stops"] = nlohmann::json::array();
  for (const SafeStopRecord& s : result.resumed_stops) out["resumed_stops"].push_back(SafeStop(s));
  return out;
}

std::string SummaryLine(const RunResult& result) {
  const auto completed = std::count_if(result.attempts.begin(), result.attempts.end(),
                                       [](const AttemptRecord& a) { return a.completed; });
  return "end=" + std::string(EndReasonName(result.reason)) +
         " attempts=" + std::to_string(result.attempts.size()) +
         " completed=" + std::to_string(completed) +
         " detections=" + std::to_string(result.detections.size());
}

}  // namespace cranepick::sequencer
