# cranepick crane model: a 1:5 scaled forestry loader crane (docs/crane.md has the drawing).
# Units are in the key names; angles in degrees here, radians inside the code.
# Frame W: origin on the floor at the slew axis, z up, x forward at slew 0.
name: cranepick-1to5

geometry:
  column_height_m: 0.75      # floor to the boom pivot
  boom_pivot_offset_m: 0.06  # slew axis to the boom pivot, radially
  boom_length_m: 0.80        # boom pivot to jib pivot
  jib_length_m: 0.55         # jib pivot to boom tip, telescope retracted
  hang_length_m: 0.32        # boom tip to grapple centre G (link, rotator, grapple body)

joints:
  slew:      {min_deg: -170, max_deg: 170, max_rate_deg_s: 25}
  boom:      {min_deg: -10,  max_deg: 65,  max_rate_deg_s: 12}  # from horizontal, up positive
  jib:       {min_deg: -115, max_deg: 0,   max_rate_deg_s: 18}  # relative to the boom
  telescope: {min_m: 0.0,    max_m: 0.40,  max_rate_m_s: 0.12}
  rotator:   {min_deg: -180, max_deg: 180, max_rate_deg_s: 45}  # grapple yaw = slew + rotator

grapple:
  min_opening_m: 0.0     # tip to tip along the closing direction
  max_opening_m: 0.30
  max_rate_m_s: 0.15
  pivot_height_m: 0.09   # jaw pivots above G
  pivot_spacing_m: 0.06
  jaw_length_m: 0.14
  plate_width_m: 0.05    # jaw plates, along the log (a grasp rectangle's h)
  jaw_thickness_m: 0.025 # room each jaw needs beside the log, beyond the opening

# Cylinders act directly across their joints. Anchors relative to the joint axis, [along, up] in
# the parent link's frame and in the child link's frame at joint angle 0.
cylinders:
  boom:  # column to main boom
    parent_anchor_m: [0.06, -0.35]
    child_anchor_m: [0.30, -0.06]
    closed_length_m: 0.32
    stroke_m: 0.30
  jib:   # main boom to jib
    parent_anchor_m: [-0.42, 0.08]
    child_anchor_m: [-0.10, 0.12]
    closed_length_m: 0.31
    stroke_m: 0.28

ik:
  position_tolerance_mm: 0.5
  yaw_tolerance_deg: 0.05
  max_attempts: 12
  default_budget_ms: 5
  # Relative cost of moving each joint, over its range, when the IK resolves the redundancy.
  redundancy_weights: {slew: 1.0, boom: 2.0, jib: 1.0, telescope: 0.5, rotator: 0.2}

# The hydraulics and the PLC that drives them (plc-emulator; plc/REGISTERS.md). Per axis, in
# SI joint units (rad or m) and sensor units: slew and rotator angle (rad), boom and jib cylinder
# stroke (m), telescope stroke (m), grapple opening (m).
hydraulics:
  scan_rate_hz: 1000         # PLC scan
  watchdog_ms: 200           # valves close when no fresh write arrives for this long
  noise_seed: 1              # sensor noise is pseudo-random but reproducible
  axes:
    # kp: proportional gain, valve opening per joint unit of error; deadband: valve opening that
    # moves nothing (spool overlap); valve_time_constant_ms: first-order valve lag;
    # extend/retract_speed: sensor units per second at full opening (retracting is faster: the
    # rod side has the smaller area); noise, quantum: sensor noise sigma and resolution;
    # in_position: tolerance in joint units for the in-position bit.
    slew:      {kp: 15, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 0.55, retract_speed: 0.55, noise: 0.0003, quantum: 0.0001, in_position: 0.006}
    boom:      {kp: 20, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 0.06, retract_speed: 0.075, noise: 0.0001, quantum: 0.0001, in_position: 0.006}
    jib:       {kp: 20, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 0.08, retract_speed: 0.10, noise: 0.0001, quantum: 0.0001, in_position: 0.006}
    telescope: {kp: 40, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 0.15, retract_speed: 0.18, noise: 0.0001, quantum: 0.0001, in_position: 0.005}
    rotator:   {kp: 10, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 1.0, retract_speed: 1.0, noise: 0.0005, quantum: 0.0002, in_position: 0.02}
    grapple:   {kp: 30, deadband: 0.03, valve_time_constant_ms: 30, extend_speed: 0.20, retract_speed: 0.25, noise: 0.0002, quantum: 0.0001, in_position: 0.01}
