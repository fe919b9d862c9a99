#pragma once

/// @file
/// crane-view's picture of the cell: the newest of every topic it reads, as the JSON the page
/// draws (docs/view.md). Fed by the DDS side (ViewFeed), read by the web side (ViewServer), each
/// on its own thread; every method is thread-safe. Nothing here writes to DDS or the PLC.

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "camera/rgbd_frame.h"
#include "kinematics/crane_model.h"
#include "kinematics/waypoints.h"
#include "messaging/messages.h"

namespace cranepick::view {

/// crane/state as crane-view keeps it.
struct CraneStateView {
  double stamp_s = 0.0;
  kinematics::JointVector measured = kinematics::JointVector::Zero();
  kinematics::JointVector setpoint = kinematics::JointVector::Zero();
  std::uint16_t plc_status = 0;
  std::string sequencer_state;
  std::string plc_link;
  std::uint64_t plc_cycles = 0;
  std::uint64_t plc_missed = 0;
  std::uint64_t plc_timeouts = 0;
  std::uint64_t plc_reconnects = 0;
};

/// crane/pick_events.
struct PickEventView {
  double stamp_s = 0.0;
  std::string run_id;
  int attempt = 0;
  std::string phase;
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();
  double yaw_W = 0.0;
  double opening = 0.0;
  std::string outcome;
};

/// sim/world_events.
struct WorldEventView {
  double stamp_s = 0.0;
  int attempt = 0;
  bool grasp = true;  ///< kind "grasp", else "release"
  std::string outcome;
  std::string ideal_outcome;
  bool in_container = false;
  int logs_left = 0;
};

/// graspd/status.
struct GraspdStatusView {
  double stamp_s = 0.0;
  std::string state;
  std::string model_id;
  std::uint64_t requests = 0;
  std::uint64_t errors = 0;
  int queued = 0;
  double last_pipeline_ms = 0.0;
};

struct ViewSettings {
  kinematics::CraneModel crane;
  kinematics::CellLayout cell;
  double depth_min_m = 0.5;  ///< the depth view's colour range
  double depth_max_m = 2.5;
  int jpeg_quality = 80;
  int latency_history = 120;  ///< graspd pipeline times kept for the plot
  int event_history = 12;     ///< pick events listed
};

/// The page's Table 3 (paper, Table 3): grasp attempts in the world and how they ended, counted
/// as crane-sim counts them: delivered when held and released in the container, otherwise a
/// physical failure when the commanded grasp would have held, else inaccurate detection.
struct TableCounts {
  int attempts = 0;
  int successes = 0;
  int inaccurate_detection = 0;
  int physical_failure = 0;
  int logs_left = -1;  ///< −1 until the world said
};

/// Seconds since the epoch on the system clock: the browser's Date.now() on the same host.
double WallClockS();

class ViewModel {
 public:
  explicit ViewModel(ViewSettings settings);

  /// Encodes the colour image and a colour-mapped depth image as JPEG (the page's two views; no
  /// depth image when the frame has none). `received_s` (WallClockS) is when crane-view took the
  /// frame from DDS: the page measures how long after it the frame was on screen.
  void OnFrame(const camera::RgbdFrame& frame, double received_s);
  void OnReply(const messaging::DetectReply& reply);
  void OnCraneState(const CraneStateView& state);
  void OnPickEvent(const PickEventView& event);
  void OnWorldEvent(const WorldEventView& event);
  void OnGraspdStatus(const GraspdStatusView& status);

  /// Grows by one with every change; the web side sends when it moved.
  std::uint64_t version() const;
  std::uint64_t frame_version() const;
  /// Grows with the changes a page shows at once rather than at its next period: a new frame, a
  /// new detection reply, the sequencer's choice in it.
  std::uint64_t urgent_version() const;

  /// Called after every change, on the thread that made it and with the model's lock held: it
  /// must not call the model back, only hand the news on (the web side posts a wake-up to its
  /// sessions). May be set or cleared while the model is fed; empty: none.
  void SetOnChange(std::function<void()> on_change);
  /// {"type":"state", …}: everything but the images (docs/view.md lists the fields).
  std::shared_ptr<const std::string> StateJson() const;
  /// {"type":"frame", "stamp_s", "received_s", "width", "height", "rgb", "depth"} with data: URLs;
  /// null when no frame came yet.
  std::shared_ptr<const std::string> FrameJson() const;

  TableCounts table() const;

 private:
  void Changed(bool urgent = false);  // with mutex_ held

  std::function<void()> on_change_;

  const ViewSettings settings_;
  mutable std::mutex mutex_;
  std::uint64_t version_ = 0;
  std::uint64_t frame_version_ = 0;
  std::uint64_t urgent_version_ = 0;
  mutable std::shared_ptr<const std::string> state_json_;  ///< cached until the next change
  std::shared_ptr<const std::string> frame_json_;
  std::optional<messaging::DetectReply> reply_;
  double reply_received_s_ = 0.0;
  std::optional<int> chosen_;         ///< candidate the sequencer chose in reply_
  std::int64_t chosen_for_seq_ = -1;  ///< the reply seq `chosen_` belongs to
  std::optional<CraneStateView> crane_;
  std::optional<CraneStateView> crane_before_;  ///< the one before, for the cycle rate
  std::optional<PickEventView> approach_;       ///< the current attempt's commanded grasp
  std::deque<PickEventView> events_;
  std::optional<GraspdStatusView> graspd_;
  std::deque<double> pipeline_ms_;
  TableCounts table_;
  bool last_held_ = false;    ///< the last world grasp held a log
  bool last_counted_ = true;  ///< the last world grasp has been classified
  std::string last_ideal_;
};

/// `data` in base64 (RFC 4648, with padding).
std::string Base64(const std::vector<std::uint8_t>& data);

/// The candidate index in a sequencer "detect" event's outcome ("OK: 12 candidates, chose 3");
/// nullopt when it chose none.
std::optional<int> ChosenCandidate(const std::string& outcome);

}  // namespace cranepick::view
