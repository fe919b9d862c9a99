#include "sim/cell/world_server.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

#include "common/config.h"
#include "kinematics/waypoints.h"
#include "plc/registers.h"
#include "sim/cell/crane_plc.h"
#include "sim/world/random.h"

namespace cranepick::sim {

namespace {

/// Where the crane waits: the sequencer's `park` section, and the grapple's opening.
plc::AxisValues ParkedAxes(const ConfigNode& sequencer, double opening) {
  const ConfigNode park = sequencer.Child("park");
  return {park.Degrees("slew_deg"),   park.Degrees("boom_deg"),    park.Degrees("jib_deg"),
          park.Number("telescope_m"), park.Degrees("rotator_deg"), opening};
}

std::chrono::nanoseconds WallFor(double simulated_seconds, double speed) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::duration<double>(simulated_seconds / speed));
}

}  // namespace

void WorldServerOptions::Validate() const {
  const auto fail = [](const std::string& what) { throw std::invalid_argument("world: " + what); };
  if (logs < 1 || logs > 255) fail("--logs must lie in 1…255 (got " + std::to_string(logs) + ")");
  if (!(speed > 0.0 && speed <= 100.0)) fail("--speed must lie in (0, 100]");
  if (!(frame_rate >= 0.0 && frame_rate <= 100.0)) fail("--frame-rate must lie in [0, 100] Hz");
  if (!(tick > 0.0 && tick <= 0.05)) fail("tick must lie in (0, 0.05] s");
  if (!(initial_opening >= 0.0)) fail("initial opening must not be negative");
}

WorldServer::WorldServer(const WorldServerOptions& options) : options_(options) {
  options_.Validate();
  const ConfigNode crane_yaml = ConfigNode::LoadFile(options_.crane_file);
  model_ = kinematics::ParseCraneModel(crane_yaml);
  camera_ = LoadCameraModel(options_.camera_file);
  const ConfigNode sequencer = ConfigNode::LoadFile(options_.sequencer_file);
  const Container container = ContainerInCell(kinematics::ParseCellLayout(sequencer.Child("cell")));
  const double opening =
      std::clamp(options_.initial_opening, model_.grapple.min_opening, model_.grapple.max_opening);
  const plc::AxisValues start = ParkedAxes(sequencer, opening);

  Scene scene = WorldScene(container, options_.logs, options_.seed);
  scene_seed_ = scene.seed;
  world_ = std::make_unique<World>(model_, std::move(scene));

  plc::PlcConfig plc_config = CranePlcConfig(model_, crane_yaml);
  // The watchdog guards the Ethernet link, whose silences are wall-clock time; the PLC counts in
  // simulated time, so at --speed K the same wall-clock limit is K times the configured time.
  plc_config.watchdog *= options_.speed;
  core_ = std::make_unique<plc::PlcCore>(plc_config, start);
  server_ = std::make_unique<plc::EmulatorServer>(*core_, options_.address, options_.port);
  runner_ = std::make_unique<plc::ScanRunner>(*core_, options_.speed);
}

WorldServer::~WorldServer() { Stop(); }

int WorldServer::logs() const {
  const std::lock_guard lock(mutex_);
  return static_cast<int>(world_->logs().size());
}

int WorldServer::logs_left() const {
  const std::lock_guard lock(mutex_);
  return world_->logs_left();
}

void WorldServer::SetCommandedGrasp(const CommandedGrasp& grasp) {
  const std::lock_guard lock(mutex_);
  world_->SetCommandedGrasp(grasp);
}

void WorldServer::Start(EventSink on_event, FrameSink on_frame) {
  if (running_.exchange(true)) throw std::logic_error("world: started twice");
  on_event_ = std::move(on_event);
  on_frame_ = std::move(on_frame);
  runner_->Start();
  server_->Start();
  tick_thread_ = std::thread([this] { TickLoop(); });
  if (options_.frame_rate > 0.0) camera_thread_ = std::thread([this] { CameraLoop(); });
}

void WorldServer::Stop() {
  running_ = false;
  if (tick_thread_.joinable()) tick_thread_.join();
  if (camera_thread_.joinable()) camera_thread_.join();
  if (server_) server_->Stop();
  if (runner_) runner_->Stop();
}

void WorldServer::TickLoop() {
  constexpr int kGrapple = static_cast<int>(plc::Axis::kGrapple);
  const auto pause = WallFor(options_.tick, options_.speed);
  double next = 0.0;
  while (running_) {
    const double now = core_->time();
    if (now >= next) {
      const plc::AxisValues axes = core_->true_joints();
      kinematics::JointVector q;
      for (int i = 0; i < kinematics::kNumJoints; ++i) q[i] = axes[i];
      std::vector<WorldEvent> events;
      std::optional<double> obstacle;
      {
        const std::lock_guard lock(mutex_);
        events = world_->Update(now, q, axes[kGrapple]);
        obstacle = world_->jaw_obstacle();
        world_events_ += events.size();
      }
      core_->SetObstacle(kGrapple, obstacle);
      if (on_event_) {
        for (const WorldEvent& event : events) on_event_(event);
      }
      ++ticks_;
      next = now + options_.tick;
    }
    std::this_thread::sleep_for(pause);
  }
}

void WorldServer::CameraLoop() {
  const Renderer renderer(camera_);
  RenderOptions render_options;
  render_options.sensor_effects = options_.sensor_effects;
  const double period = 1.0 / options_.frame_rate;
  const auto pause = std::min<std::chrono::nanoseconds>(WallFor(0.25 * period, options_.speed),
                                                        std::chrono::milliseconds(5));
  double next = 0.0;
  std::uint64_t index = 0;
  while (running_) {
    const double now = core_->time();
    if (now < next) {
      std::this_thread::sleep_for(pause);
      continue;
    }
    WorldFrame out;
    Scene scene;
    std::uint64_t events = 0;
    {
      const std::lock_guard lock(mutex_);
      scene = world_->SceneNow();
      events = world_events_;
    }
    out.time = now;
    out.wall = std::chrono::system_clock::now();
    out.index = index;
    // The sensor's noise is drawn for the world's state, not for the frame: the frames of an
    // unchanged world are the same frame, so which of them a detection gets (a matter of
    // wall-clock timing) does not change what it sees, and a seed names the same closed-loop
    // experiment. Every grasp or release draws new noise (a retry after a failed grasp sees
    // another frame, as it would on a real camera). docs/sim.md, "The camera".
    scene.seed = MixSeed(scene_seed_, events);
    out.frame = renderer.Render(scene, render_options);
    if (on_frame_) on_frame_(out);
    ++frames_;
    ++index;
    // A frame that took longer than the period is not made up for: the next one comes half a
    // period later and shows the world as it is then (the renderer never takes every core).
    next = std::max(next + period, core_->time() + 0.5 * period);
  }
}

}  // namespace cranepick::sim
