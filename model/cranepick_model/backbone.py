"""ResNet-{18, 34, 50, 101} body of configurable width with a Feature Pyramid Network.

``ResNetFPN(image)`` with image (B, 3, H, W), H and W multiples of 32, returns the FPN levels
``{"p2": (B, C, H/4, W/4), "p3": /8, "p4": /16, "p5": /32, "p6": /64}`` with C = ``fpn_channels``.
P6 is a stride-2 subsampling of P5 (max pool with kernel 1), as in torchvision's FPN.
"""

from __future__ import annotations

from torch import nn
import torch.nn.functional as F

STAGE_BLOCKS = {18: (2, 2, 2, 2), 34: (3, 4, 6, 3), 50: (3, 4, 6, 3), 101: (3, 4, 23, 3)}


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, in_ch: int, width: int, stride: int):
        super().__init__()
        out_ch = width * self.expansion
        self.conv1 = nn.Conv2d(in_ch, width, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + identity)


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, in_ch: int, width: int, stride: int):
        super().__init__()
        out_ch = width * self.expansion
        self.conv1 = nn.Conv2d(in_ch, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, out_ch, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = F.relu(self.bn1(self.conv1(x)))
        out = F.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return F.relu(out + identity)


class ResNetBody(nn.Module):
    """Stem (7x7/2 conv, 3x3/2 max pool) and four stages; returns C2..C5 (strides 4..32)."""

    def __init__(self, *, depth: int, base_width: int, frozen_stages: int = 0):
        super().__init__()
        if depth not in STAGE_BLOCKS:
            raise ValueError(f"ResNet depth must be one of {sorted(STAGE_BLOCKS)}, got {depth}")
        block = BasicBlock if depth < 50 else Bottleneck
        self.stem = nn.Sequential(nn.Conv2d(3, base_width, 7, 2, 3, bias=False), nn.BatchNorm2d(base_width),
                                  nn.ReLU(inplace=True), nn.MaxPool2d(3, 2, 1))
        in_ch = base_width
        self.stages = nn.ModuleList()
        self.out_channels = []
        for i, n in enumerate(STAGE_BLOCKS[depth]):
            width = base_width * 2 ** i
            blocks = []
            for b in range(n):
                blocks.append(block(in_ch, width, 2 if (b == 0 and i > 0) else 1))
                in_ch = width * block.expansion
            self.stages.append(nn.Sequential(*blocks))
            self.out_channels.append(in_ch)
        self.frozen_stages = frozen_stages
        frozen = [self.stem] + list(self.stages[: max(frozen_stages - 1, 0)]) if frozen_stages > 0 else []
        for module in frozen:
            for p in module.parameters():
                p.requires_grad_(False)
        self._frozen = frozen

    def train(self, mode: bool = True):
        super().train(mode)
        for module in self._frozen:
            module.eval()
        return self

    def forward(self, x):
        x = self.stem(x)
        outs = []
        for stage in self.stages:
            x = stage(x)
            outs.append(x)
        return outs


class FPN(nn.Module):
    """Lateral 1x1 convs, top-down nearest x2 upsampling, 3x3 output convs; P6 from P5."""

    def __init__(self, in_channels, out_channels: int):
        super().__init__()
        self.lateral = nn.ModuleList(nn.Conv2d(c, out_channels, 1) for c in in_channels)
        self.output = nn.ModuleList(nn.Conv2d(out_channels, out_channels, 3, padding=1) for _ in in_channels)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_uniform_(m.weight, a=1)
                nn.init.constant_(m.bias, 0)

    def forward(self, feats):
        last = self.lateral[-1](feats[-1])
        results = [self.output[-1](last)]
        for i in range(len(feats) - 2, -1, -1):
            last = self.lateral[i](feats[i]) + F.interpolate(last, scale_factor=2.0, mode="nearest")
            results.insert(0, self.output[i](last))
        results.append(F.max_pool2d(results[-1], 1, 2, 0))
        return {f"p{i + 2}": r for i, r in enumerate(results)}


class ResNetFPN(nn.Module):
    def __init__(self, *, depth: int, base_width: int, fpn_channels: int, frozen_stages: int = 0):
        super().__init__()
        self.body = ResNetBody(depth=depth, base_width=base_width, frozen_stages=frozen_stages)
        self.fpn = FPN(self.body.out_channels, fpn_channels)
        self.out_channels = fpn_channels
        for m in self.body.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        # Zero-init of the last BN in each residual branch: each block starts as identity, which
        # makes training from scratch markedly more stable.
        for m in self.body.modules():
            if isinstance(m, BasicBlock):
                nn.init.zeros_(m.bn2.weight)
            elif isinstance(m, Bottleneck):
                nn.init.zeros_(m.bn3.weight)

    def forward(self, image):
        return self.fpn(self.body(image))
