# The CoordConv ablation (issue 15, docs/benchmarks.md "CoordConv ablation"; cranepick_model/ablation.py):
# the shipped model's network with a fresh instance head, trained alone on the shipped frozen trunk
# (--init-from model/weights/default/model.pt --fresh instance_head), once per variant;
# ablation.py sets instance.coordconv per run, everything else here is the same for every row.
# Every key not given here takes its value from cranepick_model/config.py DEFAULTS; see docs/model.md.
name: ablation
seed: 1
input:
  # 0.6 x the 640x480 camera; a multiple of 32 in both directions (FPN), 4:3 like the camera.
  width: 384
  height: 288
backbone:
  depth: 18          # ResNet-18: ~4x cheaper than ResNet-101 (DESIGN.md section 6); 101 stays an option
  base_width: 32     # half the standard width; trained from scratch (no ImageNet weights here)
  fpn_channels: 64
  frozen_stages: 0   # nothing to freeze without pretrained weights (paper: 2 with ImageNet)
anchors:
  # crane-sim grasp boxes at 0.6 scale: opening w 12-25 px, jaw h 10-12 px (h/w 0.46-0.83)
  levels: [2, 3, 4]
  sizes: [[11, 16], [22, 32], [45, 64]]
  aspect_ratios: [0.5, 0.7, 1.0]
segmentation:
  channels_per_level: 32   # paper: 128 (x4 = 512)
instance:
  coordconv: rel+ddist+f25d
  radius_px: 96.0          # input pixels, about the longest log (0.36 m at 1.7 m is ~67 px here)
  alpha: 8.0               # a 5 cm height step (one log) is 0.4 in D_dist
  depth_min_m: 1.0         # working range of the ceiling camera over the pile (ground at 1.7 m)
  depth_max_m: 2.0
  reduce_channels: 32      # paper: 256
  channels: 32
  descriptor_channels: 32
  # stage 2: the head's convs dilated so one decision spans a log (~67 px = 17 cells at stride 4);
  # stage 1's receptive field of 9 cells gave masks over a third of the log
  dilations: [1, 2, 4]
  post_dilation: 2
  adain_eps: 1.0e-3        # bounds AdaIN's gain on near-constant channels (OpenCV/PyTorch parity)
  # stage 3: grasp-axis maps (coordconv.py) tell the head which way the log runs through the grasp;
  # without them stages 1-2 reached inst_iou ~0.5, the masks spreading over every nearby log
  axis_maps: true
  axis_jitter_deg: 8.0     # the bin centre of a predicted grasp is within 5 deg of its angle
  proposals_per_image: 6   # paper: 9; stage 3 had 4
loss:
  lambda_grasp: 1.0
  lambda_sem: 0.7
  lambda_inst: 0.7
train:
  batch_size: 4
  lr: 0.01                 # a fresh head (stage 3's rate)
  momentum: 0.9
  nesterov: true
  weight_decay: 0.0001
  warmup_iters: 50
  schedule: cosine
  iterations: 1200         # per variant: 6 variants x ~50 min on one thread
  trainable: [instance_head]
  checkpoint_every: 100
  log_every: 10
  threads: 1               # runs beside the development session on this 2-core machine
  rotation_deg: 360.0
  translate_px: 50.0
