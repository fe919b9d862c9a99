#pragma once

/// @file
/// `crane-sim world` without its DDS: the emulated PLC (PlcCore, served over Modbus/TCP by
/// EmulatorServer and stepped by ScanRunner `speed` times faster than real time) whose hydraulic
/// axes are the crane, the World (pile, container, grasps, releases) read from the axes' true
/// positions every `tick` of simulated time, and the ceiling camera rendering the world every
/// 1/frame_rate of simulated time. Events and frames go to callbacks, which the DDS side
/// (world_dds.h) publishes.
///
/// Threads: the PLC scan, the Modbus server, the world tick and the camera each run on their own;
/// the callbacks are called on the world tick's (events) and the camera's (frames) threads.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "common/install_paths.h"
#include "kinematics/crane_model.h"
#include "plc/emulator/emulator_server.h"
#include "plc/emulator/plc_core.h"
#include "sim/render/camera.h"
#include "sim/render/renderer.h"
#include "sim/world/world.h"

namespace cranepick::sim {

struct WorldServerOptions {
  std::filesystem::path crane_file = cranepick::DefaultConfig("crane.yaml");
  std::filesystem::path camera_file = cranepick::DefaultConfig("camera.yaml");
  /// Its `cell` (container) and `park` (where the crane starts) sections.
  std::filesystem::path sequencer_file = cranepick::DefaultConfig("sequencer.yaml");
  std::uint64_t seed = 1;
  int logs = 5;        ///< logs dropped on the pile (a log that finds no place is left out)
  double speed = 1.0;  ///< simulated time per real time
  std::string address = "127.0.0.1";
  std::uint16_t port = 5020;      ///< 0: any free port
  double frame_rate = 1.0;        ///< camera frames per simulated second; 0: no camera
  double tick = 0.005;            ///< s of simulated time between world updates
  double initial_opening = 0.10;  ///< m, the grapple at start
  bool sensor_effects = true;     ///< false: an ideal camera (exact depth, no noise)

  /// Throws std::invalid_argument naming the option that is out of range.
  void Validate() const;
};

/// A rendered frame and when it shows the world.
struct WorldFrame {
  Frame frame;
  double time = 0.0;                           ///< simulated s
  std::chrono::system_clock::time_point wall;  ///< real time of the snapshot
  std::uint64_t index = 0;
};

class WorldServer final {
 public:
  using EventSink = std::function<void(const WorldEvent&)>;
  using FrameSink = std::function<void(const WorldFrame&)>;

  /// Loads the configs, builds the pile, binds the Modbus port. Throws ConfigError for a bad
  /// config, std::invalid_argument for bad options, std::runtime_error when the port is taken.
  explicit WorldServer(const WorldServerOptions& options);
  ~WorldServer();
  WorldServer(const WorldServer&) = delete;
  WorldServer& operator=(const WorldServer&) = delete;

  /// Starts the PLC, the Modbus server, the world and the camera. Call once.
  void Start(EventSink on_event, FrameSink on_frame);
  /// Stops and joins everything (idempotent).
  void Stop();

  std::uint16_t port() const { return server_->port(); }
  int logs() const;
  int logs_left() const;
  const CameraModel& camera() const { return camera_; }
  const kinematics::CraneModel& model() const { return model_; }
  /// Simulated time, s.
  double time() const { return core_->time(); }
  /// Thread-safe.
  void SetCommandedGrasp(const CommandedGrasp& grasp);
  /// Frames handed to the frame sink so far, and world updates done so far (thread-safe): a
  /// watchdog tells a stalled camera or world tick by these not moving.
  std::uint64_t frames() const { return frames_.load(); }
  std::uint64_t ticks() const { return ticks_.load(); }

 private:
  void TickLoop();
  void CameraLoop();

  WorldServerOptions options_;
  kinematics::CraneModel model_;
  CameraModel camera_;
  std::unique_ptr<plc::PlcCore> core_;
  std::unique_ptr<plc::EmulatorServer> server_;
  std::unique_ptr<plc::ScanRunner> runner_;
  mutable std::mutex mutex_;  // guards world_
  std::unique_ptr<World> world_;
  std::uint64_t world_events_ = 0;  // grasps and releases so far; guarded by mutex_
  std::uint64_t scene_seed_ = 0;
  EventSink on_event_;
  FrameSink on_frame_;
  std::atomic<bool> running_{false};
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::uint64_t> ticks_{0};
  std::thread tick_thread_;
  std::thread camera_thread_;
};

}  // namespace cranepick::sim
