# crane-sequencer: the cell around the crane and where the crane waits (W frame, degrees).
cell:
  safe_height_m: 0.55       # G height for every sideways motion, above the pile and the container
  release_height_m: 0.12    # G above the container floor when the log is released
  container:                # floor centre of the container and its long axis
    x_m: 0.15
    y_m: 1.30
    z_m: 0.0
    yaw_deg: 0.0
    length_m: 1.00          # outside, along the long axis (logs are up to 0.90 m long)
    width_m: 0.40
    height_m: 0.12          # wall height

# Parking configuration, outside the ceiling camera's view.
park:
  slew_deg: -90
  boom_deg: 45
  jib_deg: -95
  telescope_m: 0.0
  rotator_deg: 0
