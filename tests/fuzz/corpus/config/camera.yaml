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

# Depth as the stereo camera computes it: the colour camera is the left eye, a second camera
# baseline_m to its right; OpenCV's StereoSGBM matches the two grey images (docs/sim.md, "Stereo
# depth", gives the source of each number). model: ideal gives the exact depth (tests only).
depth:
  model: stereo
  min_m: 0.8           # the matcher's search range: nearer or farther gets no depth
  max_m: 3.0
  baseline_m: 0.12     # ZED, ZED 2, ZED 2i
  matcher:
    block_px: 5              # matching block side
    p1: 8                    # smoothness penalties per block pixel (OpenCV's P1, P2 over block²)
    p2: 32
    uniqueness_percent: 10   # best match must beat the second best by this much, else a hole
    speckle_window_px: 100   # disparity blobs smaller than this are removed
    speckle_range_px: 2      # disparity variation inside one blob
    left_right_max_px: 1     # left-right check
    pre_filter_cap: 31

colour:
  exposure_range: [0.8, 1.2]  # gain drawn per frame
  vignetting: 0.25            # brightness lost in the image corners
  noise_levels: 2.0           # sensor noise, standard deviation in 8-bit levels
