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
