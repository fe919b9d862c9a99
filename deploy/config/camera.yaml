# The ceiling RGB-D camera over the log pile (a ZED-like stereo camera), as crane-sim renders it
# and as graspd will project detections with it. docs/sim.md explains every key.
# Frame C is OpenCV's: x right, y down, z forward. Pixel centres lie at integer coordinates.
name: zed-ceiling

intrinsics:
  width_px: 640
  height_px: 480
  fx_px: 530.0
  fy_px: 530.0
  cx_px: 319.5
  cy_px: 239.5

# X_WC, the camera pose in the crane frame W (origin on the floor at the slew axis, z up).
# R_WC = Rz(yaw)·Ry(pitch)·Rx(roll). Roll 180° turns the optical axis straight down; yaw −90° then
# puts image right along W −y and image down along W −x (the crane at the bottom of the image).
# 1.7 m above the centre of the pile area (x 0.9…1.55 m, y −0.4…0.4 m): the floor in view spans
# about x 0.45…1.99 m and y −1.03…1.03 m.
pose:
  position_m: [1.22, 0.0, 1.70]
  rpy_deg: [180.0, 0.0, -90.0]

# Stereo depth: z = fx·baseline/disparity, with disparity noise in pixels (about 4 mm at 1.7 m).
depth:
  min_m: 0.3
  max_m: 10.0
  baseline_m: 0.12
  disparity_noise_px: 0.08
  edge_jump_m: 0.01        # a larger depth step between neighbours gives no depth at either side
  dropout_fraction: 0.002  # sparse pixels without depth

colour:
  exposure_range: [0.8, 1.2]  # gain drawn per frame
  vignetting: 0.25            # brightness lost in the image corners
  noise_levels: 2.0           # sensor noise, standard deviation in 8-bit levels
