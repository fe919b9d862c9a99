"""Segmentation branch: Mini-DeepLab backbone, semantic (fore-/background) head, instance selection head.

Shapes (B images, P point proposals, h x w = H/4 x W/4):

* ``SegmentationBackbone``: FPN levels p2..p5 -> (B, L * c, h, w), one Mini-DeepLab per level, each
  upsampled bilinearly (half-pixel centres) to stride 4 and concatenated (paper: 4 x 128 = 512).
* ``SemanticHead``: (B, Cs, h, w) -> (B, 2, h, w) logits (class 1 = foreground).
* ``InstanceHead`` (exported as instance_head.onnx, batch 1 in OpenCV DNN): segmentation features
  (P, Cs, h, w), CoordConv maps (P, K, h, w) and the point descriptor (P, Cs, 1, 1) -> mask logits
  (P, 1, h, w).
"""

from __future__ import annotations

import torch
from torch import nn
import torch.nn.functional as F


def conv_relu_bn(in_ch: int, out_ch: int, dilation: int = 1) -> nn.Sequential:
    """3x3 convolution followed by ReLU and batch norm (the paper's order)."""
    return nn.Sequential(nn.Conv2d(in_ch, out_ch, 3, padding=dilation, dilation=dilation, bias=False),
                         nn.ReLU(inplace=True), nn.BatchNorm2d(out_ch))


class MiniDeepLab(nn.Module):
    """Mini-DeepLab (Porzi et al., Seamless Scene Segmentation) without its pooling branch: a 3x3 conv,
    then a plain and a dilated 3x3 conv side by side, concatenated and fused by a 1x1 conv.

    The global-pooling branch is left out because broadcasting a pooled N x C x 1 x 1 tensor back over
    the map is not something OpenCV 4.6 DNN imports reliably; the dilated branch keeps the context."""

    def __init__(self, in_ch: int, out_ch: int, dilation: int):
        super().__init__()
        half = max(out_ch // 2, 1)
        self.conv_in = conv_relu_bn(in_ch, out_ch)
        self.local = conv_relu_bn(out_ch, half)
        self.context = conv_relu_bn(out_ch, out_ch - half, dilation)
        self.fuse = nn.Conv2d(out_ch, out_ch, 1)

    def forward(self, x):
        x = self.conv_in(x)
        return self.fuse(torch.cat([self.local(x), self.context(x)], dim=1))


class SegmentationBackbone(nn.Module):
    def __init__(self, in_ch: int, channels_per_level: int, levels, dilation: int):
        super().__init__()
        self.levels = list(levels)
        self.modules_per_level = nn.ModuleList(MiniDeepLab(in_ch, channels_per_level, dilation) for _ in self.levels)
        self.out_channels = channels_per_level * len(self.levels)

    def forward(self, features: dict):
        outs = []
        for level, module in zip(self.levels, self.modules_per_level):
            y = module(features[f"p{level}"])
            if level > 2:
                y = F.interpolate(y, scale_factor=float(2 ** (level - 2)), mode="bilinear", align_corners=False)
            outs.append(y)
        return torch.cat(outs, dim=1)


class SemanticHead(nn.Module):
    def __init__(self, in_ch: int, num_classes: int = 2):
        super().__init__()
        self.classifier = nn.Conv2d(in_ch, num_classes, 1)

    def forward(self, x):
        return self.classifier(x)


def spatial_mean(x: torch.Tensor) -> torch.Tensor:
    """Mean over (H, W), keepdim, as a mean over W followed by a mean over H: the same value (every row
    has W elements), but it exports as two ReduceMean nodes. OpenCV 4.6 DNN evaluates ReduceMean over
    axes (2, 3) as one sequential float32 sum over all H x W cells (6,912 at 72 x 96), whose rounding
    error (relative 1e-5 here, PyTorch's pairwise sum 1e-7) AdaIN's division by small standard deviations
    turned into 1e-4..4e-4 in the trained head's mask logits; sums over 96 and then 72 are about 40x
    more accurate."""
    return x.mean(dim=3, keepdim=True).mean(dim=2, keepdim=True)


class AdaIN(nn.Module):
    """Adaptive instance normalisation: x normalised per sample and channel over space, then scaled
    and shifted by (gamma, beta) = ``fc(descriptor)`` (1x1 convs on (P, Cs, 1, 1)).

    Written out as mean and variance (ReduceMean, Sqrt, Div) rather than InstanceNormalization so
    that it exports to the operations OpenCV 4.6 DNN imports. Each spatial mean is taken over the
    width first and then over the height (two ReduceMean nodes, see :func:`spatial_mean`)."""

    def __init__(self, channels: int, descriptor_in: int, descriptor_channels: int, eps: float = 1e-5):
        super().__init__()
        self.channels, self.eps = channels, eps
        self.fc1 = nn.Conv2d(descriptor_in, descriptor_channels, 1)
        self.fc2 = nn.Conv2d(descriptor_channels, descriptor_channels, 1)
        self.affine = nn.Conv2d(descriptor_channels, 2 * channels, 1)
        nn.init.normal_(self.affine.weight, std=0.01)
        with torch.no_grad():
            self.affine.bias.zero_()
            self.affine.bias[:channels] = 1.0  # gamma starts at 1: plain instance norm

    def forward(self, x, descriptor):
        d = torch.relu(self.fc1(descriptor))
        d = torch.relu(self.fc2(d))
        params = self.affine(d)
        gamma, beta = params[:, : self.channels], params[:, self.channels:]
        mean = spatial_mean(x)
        centred = x - mean
        var = spatial_mean(centred * centred)
        return centred / torch.sqrt(var + self.eps) * gamma + beta


class InstanceHead(nn.Module):
    """AdaptIS-style instance selection head with depth-aware CoordConv maps (paper §4.2.3)."""

    def __init__(self, seg_channels: int, coord_channels: int, reduce_channels: int, channels: int,
                 descriptor_channels: int, dilations=(1, 1, 1), post_dilation: int = 1, adain_eps: float = 1e-5):
        """``dilations`` of the three convs before AdaIN and ``post_dilation`` of the one after it widen
        the receptive field along a log (weights keep their shapes, so a checkpoint trained with other
        dilations loads); ``adain_eps`` bounds how much AdaIN amplifies a nearly constant channel."""
        super().__init__()
        self.coord_channels = coord_channels
        self.reduce = nn.Conv2d(seg_channels + coord_channels, reduce_channels, 1)
        d1, d2, d3 = dilations
        self.convs = nn.Sequential(conv_relu_bn(reduce_channels, channels, d1), conv_relu_bn(channels, channels, d2),
                                   conv_relu_bn(channels, channels, d3))
        self.adain = AdaIN(channels, seg_channels, descriptor_channels, eps=adain_eps)
        self.post = conv_relu_bn(channels, channels, post_dilation)
        self.logits = nn.Conv2d(channels, 1, 1)

    def forward(self, seg_features, coord_maps, descriptor):
        x = torch.cat([seg_features, coord_maps], dim=1) if self.coord_channels else seg_features
        return self._tail(self.reduce(x), descriptor)

    def forward_shared(self, seg_features, batch_index, coord_maps, descriptor):
        """Same as ``forward(seg_features[batch_index], coord_maps, descriptor)`` for P proposals on
        B images (seg_features (B, Cs, h, w)), but the 1x1 reduction of the segmentation features runs
        once per image: the 1x1 conv of a concatenation is the sum of 1x1 convs of its parts."""
        cs = seg_features.shape[1]
        weight = self.reduce.weight
        x = F.conv2d(seg_features, weight[:, :cs], self.reduce.bias)[batch_index]
        if self.coord_channels:
            x = x + F.conv2d(coord_maps, weight[:, cs:])
        return self._tail(x, descriptor)

    def _tail(self, x, descriptor):
        return self._after_first_conv(self.convs[0][0](x), descriptor)

    def _after_first_conv(self, pre, descriptor):
        """The head from the first 3x3 conv's output ``pre`` (before its ReLU) on; ``pre`` is left as
        it is (no in-place ReLU), so a shared one can serve several masks."""
        x = self.convs[0][2](torch.relu(pre))
        x = self.adain(self.convs[2](self.convs[1](x)), descriptor)
        return self.logits(self.post(x))

    def shared_features(self, seg_features):
        """What every mask of an image shares: the first 3x3 conv (bias included) of the 1x1 reduction
        of the segmentation features alone, (B, C, h, w), before its ReLU.

        The reduction and that conv are linear and the conv pads with zeros, so for the concatenation
        x = [seg, maps] conv0(reduce(x)) = conv0(W_seg seg + b) + conv0'(maps), where conv0' is conv0
        composed with the reduction's CoordConv columns (:meth:`coord_kernel`, no bias): a padded cell
        is 0 in both parts, so the border cells stay exact. :meth:`forward_from_shared` adds the
        second part per mask."""
        cs = seg_features.shape[1]
        reduced = F.conv2d(seg_features, self.reduce.weight[:, :cs], self.reduce.bias)
        return self.convs[0][0](reduced)

    def coord_kernel(self) -> torch.Tensor:
        """The first 3x3 conv composed with the reduction's CoordConv columns: W_m[c, k] =
        sum_r W_0[c, r] W_reduce[r, Cs + k], shape (C, K, 3, 3), summed in float64."""
        w0 = self.convs[0][0].weight
        w_maps = self.reduce.weight[:, self.reduce.in_channels - self.coord_channels:, 0, 0]
        composed = torch.matmul(w0.double().permute(0, 2, 3, 1), w_maps.double())
        return composed.permute(0, 3, 1, 2).contiguous().to(w0.dtype)

    def forward_from_shared(self, shared, coord_maps, descriptor, coord_kernel=None):
        """Same as ``forward(seg_features, coord_maps, descriptor)`` given ``shared =
        shared_features(seg_features)`` (broadcast over the masks when it has one image): per mask,
        only the CoordConv maps go through the reduction and the first conv. ``coord_kernel``:
        :meth:`coord_kernel` computed beforehand (the export passes it as a constant)."""
        pre = shared
        if self.coord_channels:
            first = self.convs[0][0]
            kernel = self.coord_kernel() if coord_kernel is None else coord_kernel
            pre = pre + F.conv2d(coord_maps, kernel, padding=first.padding, dilation=first.dilation)
        return self._after_first_conv(pre, descriptor)


def point_descriptors(seg_features: torch.Tensor, points_xy: torch.Tensor, batch_index: torch.Tensor,
                      stride: int) -> torch.Tensor:
    """The segmentation feature vector (P, Cs, 1, 1) of the cell containing each point (input pixels):
    cell (floor(y / stride), floor(x / stride)) clamped to the map."""
    _, _, h, w = seg_features.shape
    cols = torch.floor(points_xy[:, 0] / stride).long().clamp(0, w - 1)
    rows = torch.floor(points_xy[:, 1] / stride).long().clamp(0, h - 1)
    return seg_features[batch_index, :, rows, cols][:, :, None, None]
