# A tiny network for tests and quick experiments: 128x96 input, narrow layers. Not a useful model.
name: tiny
seed: 3
input: {width: 128, height: 96}
backbone: {depth: 18, base_width: 8, fpn_channels: 16}
anchors:
  levels: [2, 3, 4]
  sizes: [[8], [16], [32]]
rpn: {conv_channels: 16, pre_nms_top_n_train: 300, post_nms_top_n_train: 100, batch_per_image: 128}
roi: {hidden_channels: 64, batch_per_image: 64}
segmentation: {channels_per_level: 8}
instance: {reduce_channels: 16, channels: 16, descriptor_channels: 16, radius_px: 40.0, axis_maps: true}
train: {batch_size: 2, lr: 0.02, warmup_iters: 20, iterations: 200, checkpoint_every: 50, log_every: 10}
