#pragma once

/// @file
/// One hydraulic axis of the emulated crane: proportional valve, actuator and sensor.

#include <functional>
#include <optional>
#include <random>

namespace cranepick::plc {

/// Parameters of one axis, in the axis's sensor units (rad for slew and rotator angle, m for
/// cylinder stroke, telescope stroke and grapple opening) unless noted.
struct HydraulicAxisParams {
  double kp = 1.0;                    ///< valve opening per joint unit of error
  double deadband = 0.0;              ///< valve opening below which nothing flows, in [0, 1)
  double valve_time_constant = 0.03;  ///< s, first-order lag of the spool
  double extend_speed = 1.0;          ///< sensor units/s at full opening, sensor value rising
  double retract_speed = 1.0;         ///< sensor units/s at full opening, sensor value falling
  double noise = 0.0;                 ///< sensor noise sigma
  double quantum = 0.0;               ///< sensor resolution (0: none)
  double end_stop_min = 0.0;          ///< mechanical end stops
  double end_stop_max = 1.0;
  double in_position = 0.0;  ///< joint units
};

/// The map between an axis's joint value and its sensor value, with ds/dq: the identity for
/// directly measured axes, a cylinder stroke map for the boom and the jib.
struct SensorMap {
  std::function<double(double)> sensor_from_joint = [](double q) { return q; };
  std::function<double(double)> joint_from_sensor = [](double s) { return s; };
  std::function<double(double)> sensor_rate = [](double /*q*/) { return 1.0; };
};

/// A proportional valve driving an actuator with end stops, and a noisy quantised sensor.
///
/// Each step: the commanded opening u ∈ [−1, 1] (positive: joint value rising) turns into a
/// spool opening through the deadband (overlap removed, remainder rescaled) and a first-order lag;
/// the actuator moves at spool·speed, with speed depending on whether the sensor value rises
/// (extend) or falls (retract); the end stops clamp it. Valves closed hold the axis still.
class HydraulicAxis {
 public:
  HydraulicAxis(const HydraulicAxisParams& params, SensorMap map, double initial_joint,
                std::uint64_t noise_seed);

  /// Advances by dt (s) with commanded valve opening u (clamped to [−1, 1]).
  void Step(double u, double dt);
  /// Forces the valve shut at once (watchdog, stop): no flow from this step on.
  void CloseValve() { spool_ = 0.0; }

  double joint() const { return joint_; }    ///< true joint value
  double sensor() const { return sensor_; }  ///< true sensor value
  double measured_sensor() const { return measured_sensor_; }
  double measured_joint() const { return measured_joint_; }
  double valve() const { return spool_; }  ///< spool opening, joint direction
  const HydraulicAxisParams& params() const { return params_; }

  /// Puts the actuator somewhere (world set-up, tests).
  void Reset(double joint);
  /// Something in the actuator's way (the simulated world's log between the grapple's jaws):
  /// while set, the sensor value stops at `sensor_min` instead of falling below it; an actuator
  /// already below stays where it is (it is never pushed back). nullopt removes the obstacle.
  void SetObstacle(std::optional<double> sensor_min) { obstacle_ = sensor_min; }

 private:
  void Measure();

  HydraulicAxisParams params_;
  SensorMap map_;
  double joint_ = 0.0;
  double sensor_ = 0.0;
  double spool_ = 0.0;  // joint direction: positive moves the joint value up
  double measured_sensor_ = 0.0;
  double measured_joint_ = 0.0;
  std::optional<double> obstacle_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
};

}  // namespace cranepick::plc
