#pragma once

/// @file
/// The PLC's setpoint interpolation: the reference moves linearly from where it is to the new
/// setpoint at the axis's rate limit, so a setpoint change never becomes a step for the valve
/// (the paper: "to avoid sudden motions and unwanted pressure spikes").

namespace cranepick::plc {

/// One scan of the linear ramp: `reference` moved towards `setpoint` by at most `max_rate·dt`.
/// Reaches the setpoint exactly and stays there. Units: any, consistently (rad or m, per s, s).
constexpr double RampToward(double reference, double setpoint, double max_rate, double dt) {
  const double step = max_rate * dt;
  const double remaining = setpoint - reference;
  if (remaining <= step && remaining >= -step) return setpoint;
  return remaining > 0.0 ? reference + step : reference - step;
}

}  // namespace cranepick::plc
