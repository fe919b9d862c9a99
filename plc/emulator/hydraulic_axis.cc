#include "plc/emulator/hydraulic_axis.h"

#include <algorithm>
#include <cmath>

namespace cranepick::plc {

HydraulicAxis::HydraulicAxis(const HydraulicAxisParams& params, SensorMap map, double initial_joint,
                             std::uint64_t noise_seed)
    : params_(params), map_(std::move(map)), rng_(noise_seed) {
  Reset(initial_joint);
}

void HydraulicAxis::Reset(double joint) {
  sensor_ = std::clamp(map_.sensor_from_joint(joint), params_.end_stop_min, params_.end_stop_max);
  joint_ = map_.joint_from_sensor(sensor_);
  spool_ = 0.0;
  Measure();
}

void HydraulicAxis::Step(double u, double dt) {
  u = std::clamp(u, -1.0, 1.0);
  // Spool overlap: openings inside the deadband pass no oil; the rest is rescaled to [0, 1].
  const double magnitude = std::abs(u);
  const double effective =
      magnitude <= params_.deadband
          ? 0.0
          : std::copysign((magnitude - params_.deadband) / (1.0 - params_.deadband), u);
  const double alpha = std::min(1.0, dt / params_.valve_time_constant);
  spool_ += alpha * (effective - spool_);

  // The valve drives the actuator in sensor space; the joint direction maps through ds/dq.
  const double direction = map_.sensor_rate(joint_) >= 0.0 ? 1.0 : -1.0;
  const double sensor_opening = spool_ * direction;
  const double speed = sensor_opening >= 0.0 ? params_.extend_speed : params_.retract_speed;
  const double lower = obstacle_ ? std::max(params_.end_stop_min, std::min(*obstacle_, sensor_))
                                 : params_.end_stop_min;
  sensor_ = std::clamp(sensor_ + sensor_opening * speed * dt, lower, params_.end_stop_max);
  joint_ = map_.joint_from_sensor(sensor_);
  Measure();
}

void HydraulicAxis::Measure() {
  double s = sensor_ + params_.noise * noise_(rng_);
  if (params_.quantum > 0.0) s = std::round(s / params_.quantum) * params_.quantum;
  measured_sensor_ = std::clamp(s, params_.end_stop_min, params_.end_stop_max);
  measured_joint_ = map_.joint_from_sensor(measured_sensor_);
}

}  // namespace cranepick::plc
