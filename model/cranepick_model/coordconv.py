"""Depth-aware CoordConv (paper §4.2.3 and supplement; DESIGN.md §3).

The maps are computed at the segmentation-feature resolution (stride ``s`` = 4 input pixels) for a
point proposal ``p = (p_x, p_y)`` given in input pixels. Feature cell (row i, column j) stands for the
input pixel ``x_j = j*s + (s-1)/2``, ``y_i = i*s + (s-1)/2`` (the centre of its s x s block).

Normalised depth per cell, ``D``: input-resolution depth ``z`` in metres (NaN, inf or <= 0 invalid) is
mapped to ``clip((z - depth_min) / (depth_max - depth_min), 0, 1)``; each cell takes the mean over
the valid pixels of its block, and 1.0 (the far end of the working range) where none is valid.
``D(p)`` is the value of the cell that contains p, ``(floor(p_y / s), floor(p_x / s))`` clamped.

Maps, each clamped to [-1, 1]::

    X_rel = (x - p_x) / R          Y_rel = (y - p_y) / R
    D_dist = alpha * (D - D(p))    F_2.5D = sqrt(X_rel^2 + Y_rel^2 + D_dist^2)   (X, Y, D_dist unclamped)
    D_sim = exp(beta * |D - D(p)|) - 1
    H_dist^c = alpha * (H^c - H^c(p)), c = 1..3 (HHA for a ceiling camera, see :func:`hha_channels`)

Variants and their channel order:

=================  =====================================
``none``           (no maps)
``rel``            X_rel, Y_rel
``rel+ddist``      X_rel, Y_rel, D_dist  (the issue-15 ablation's step between rel and full DACC)
``rel+ddist+f25d`` X_rel, Y_rel, D_dist, F_2.5D  (default)
``rel+dsim``       X_rel, Y_rel, D_sim
``rel+hha``        X_rel, Y_rel, H_dist^1, H_dist^2, H_dist^3
=================  =====================================

Grasp-axis maps (cranepick's addition, ``instance.axis_maps``; appended after the variant's maps): for a
point proposal that is a grasp centre with closing direction ``theta`` (DESIGN.md grasp convention:
counter-clockwise on screen from +x, so the direction in pixel coordinates (x right, y down) is
``(cos theta, -sin theta)``), with ``dx = x - p_x``, ``dy = y - p_y``::

    A_across = |dx cos theta - dy sin theta| / R     (distance along the closing direction: across the log)
    A_along  = |dx sin theta + dy cos theta| / R     (distance along the log's axis)

both clamped to [0, 1]. The absolute values make them the same for theta and theta + 180 deg. During
training theta comes from the principal axis of the instance's mask (see data.py), at inference from
the grasp.

Numpy functions are the reference (shared test vectors in tests/data/coordconv_vectors.json, also
checked by the C++ side); the torch functions compute the same maps batched for training.
"""

from __future__ import annotations

import math

import numpy as np
import torch

CHANNELS = {"none": 0, "rel": 2, "rel+ddist": 3, "rel+ddist+f25d": 4, "rel+dsim": 3, "rel+hha": 5}
MIN_METRIC_DEPTH_M = 0.05


def num_channels(variant: str) -> int:
    if variant not in CHANNELS:
        raise ValueError(f"unknown CoordConv variant '{variant}' (known: {', '.join(CHANNELS)})")
    return CHANNELS[variant]


def feature_depth(depth_m: np.ndarray, stride: int, depth_min_m: float, depth_max_m: float) -> np.ndarray:
    """Normalised per-cell depth (H/stride, W/stride) float32 from input-resolution depth in metres."""
    depth = np.asarray(depth_m, np.float64)
    h, w = depth.shape
    if h % stride or w % stride:
        raise ValueError(f"depth size {w}x{h} is not a multiple of the stride {stride}")
    valid = np.isfinite(depth) & (depth > 0)
    norm = np.where(valid, np.clip((np.where(valid, depth, 0) - depth_min_m) / (depth_max_m - depth_min_m), 0, 1), 0)
    blocks = norm.reshape(h // stride, stride, w // stride, stride)
    counts = valid.reshape(h // stride, stride, w // stride, stride).sum(axis=(1, 3))
    sums = blocks.sum(axis=(1, 3))
    return np.where(counts > 0, sums / np.maximum(counts, 1), 1.0).astype(np.float32)


def hha_channels(depth_feat: np.ndarray, stride: int, depth_min_m: float, depth_max_m: float,
                 focal_px: float) -> np.ndarray:
    """HHA-like channels (3, h, w) in [0, 1] for a camera looking straight down (gravity along +z):

    1. disparity ``(1/z - 1/z_max) / (1/z_min - 1/z_max)``, z the cell's metric depth (at least 5 cm);
    2. height above the far end of the working range, ``1 - D``;
    3. angle of the surface normal with gravity over 90 deg, from central depth differences (edge cells
       repeat the border), one cell spanning ``stride * z / focal_px`` metres.
    """
    d = np.asarray(depth_feat, np.float64)
    z = np.maximum(depth_min_m + d * (depth_max_m - depth_min_m), MIN_METRIC_DEPTH_M)
    z_lo = max(depth_min_m, MIN_METRIC_DEPTH_M)
    disparity = np.clip((1.0 / z - 1.0 / depth_max_m) / (1.0 / z_lo - 1.0 / depth_max_m), 0, 1)
    height = 1.0 - d
    zp = np.pad(z, 1, mode="edge")
    dzdx = (zp[1:-1, 2:] - zp[1:-1, :-2]) / 2.0
    dzdy = (zp[2:, 1:-1] - zp[:-2, 1:-1]) / 2.0
    cell_m = stride * z / focal_px
    slope = np.sqrt((dzdx / cell_m) ** 2 + (dzdy / cell_m) ** 2)
    angle = np.arctan(slope) / (math.pi / 2.0)
    return np.stack([disparity, height, angle]).astype(np.float32)


def _proposal_cell(point_xy, stride: int, h: int, w: int) -> tuple[int, int]:
    col = min(max(int(math.floor(point_xy[0] / stride)), 0), w - 1)
    row = min(max(int(math.floor(point_xy[1] / stride)), 0), h - 1)
    return row, col


def coordconv_maps(depth_feat: np.ndarray, point_xy, *, variant: str, stride: int, radius_px: float,
                   alpha: float, beta: float = 1.0, depth_min_m: float = 0.5, depth_max_m: float = 3.5,
                   focal_px: float = 525.0) -> np.ndarray:
    """The CoordConv maps (K, h, w) float32 for one point proposal (input pixels), reference version."""
    k = num_channels(variant)
    d = np.asarray(depth_feat, np.float64)
    h, w = d.shape
    if k == 0:
        return np.zeros((0, h, w), np.float32)
    xs = np.arange(w, dtype=np.float64) * stride + (stride - 1) / 2.0
    ys = np.arange(h, dtype=np.float64) * stride + (stride - 1) / 2.0
    x_rel = np.broadcast_to((xs[None, :] - point_xy[0]) / radius_px, (h, w))
    y_rel = np.broadcast_to((ys[:, None] - point_xy[1]) / radius_px, (h, w))
    row, col = _proposal_cell(point_xy, stride, h, w)
    maps = [x_rel, y_rel]
    if variant in ("rel+ddist", "rel+ddist+f25d"):
        d_dist = alpha * (d - d[row, col])
        maps.append(d_dist)
        if variant == "rel+ddist+f25d":
            maps.append(np.sqrt(x_rel ** 2 + y_rel ** 2 + d_dist ** 2))
    elif variant == "rel+dsim":
        maps.append(np.exp(beta * np.abs(d - d[row, col])) - 1.0)
    elif variant == "rel+hha":
        hha = hha_channels(d, stride, depth_min_m, depth_max_m, focal_px).astype(np.float64)
        maps += [alpha * (c - c[row, col]) for c in hha]
    return np.clip(np.stack(maps), -1.0, 1.0).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# torch, batched (training)


def feature_depth_torch(depth_m: torch.Tensor, stride: int, depth_min_m: float, depth_max_m: float) -> torch.Tensor:
    """(B, H, W) metres -> (B, H/stride, W/stride) normalised cell depth; as :func:`feature_depth`."""
    valid = torch.isfinite(depth_m) & (depth_m > 0)
    safe = torch.where(valid, depth_m, torch.zeros_like(depth_m))
    norm = torch.where(valid, ((safe - depth_min_m) / (depth_max_m - depth_min_m)).clamp(0, 1),
                       torch.zeros_like(depth_m))
    sums = torch.nn.functional.avg_pool2d(norm[:, None], stride, stride)[:, 0] * stride * stride
    counts = torch.nn.functional.avg_pool2d(valid[:, None].float(), stride, stride)[:, 0] * stride * stride
    return torch.where(counts > 0.5, sums / counts.clamp(min=1), torch.ones_like(sums))


def hha_channels_torch(depth_feat: torch.Tensor, stride: int, depth_min_m: float, depth_max_m: float,
                       focal_px: float) -> torch.Tensor:
    """(B, h, w) -> (B, 3, h, w); as :func:`hha_channels`."""
    z = (depth_min_m + depth_feat * (depth_max_m - depth_min_m)).clamp(min=MIN_METRIC_DEPTH_M)
    z_lo = max(depth_min_m, MIN_METRIC_DEPTH_M)
    disparity = ((1.0 / z - 1.0 / depth_max_m) / (1.0 / z_lo - 1.0 / depth_max_m)).clamp(0, 1)
    height = 1.0 - depth_feat
    zp = torch.nn.functional.pad(z[:, None], (1, 1, 1, 1), mode="replicate")[:, 0]
    dzdx = (zp[:, 1:-1, 2:] - zp[:, 1:-1, :-2]) / 2.0
    dzdy = (zp[:, 2:, 1:-1] - zp[:, :-2, 1:-1]) / 2.0
    cell_m = stride * z / focal_px
    angle = torch.atan(torch.sqrt((dzdx / cell_m) ** 2 + (dzdy / cell_m) ** 2)) / (math.pi / 2.0)
    return torch.stack([disparity, height, angle], dim=1)


def coordconv_maps_torch(depth_feat: torch.Tensor, points_xy: torch.Tensor, batch_index: torch.Tensor, *,
                         variant: str, stride: int, radius_px: float, alpha: float, beta: float = 1.0,
                         depth_min_m: float = 0.5, depth_max_m: float = 3.5,
                         focal_px: float = 525.0) -> torch.Tensor:
    """Maps (P, K, h, w) for P proposals ``points_xy`` (P, 2) on images ``batch_index`` (P,) of
    ``depth_feat`` (B, h, w)."""
    k = num_channels(variant)
    _, h, w = depth_feat.shape
    p = points_xy.shape[0]
    if k == 0:
        return depth_feat.new_zeros((p, 0, h, w))
    xs = torch.arange(w, dtype=depth_feat.dtype) * stride + (stride - 1) / 2.0
    ys = torch.arange(h, dtype=depth_feat.dtype) * stride + (stride - 1) / 2.0
    px = points_xy[:, 0].to(depth_feat.dtype)
    py = points_xy[:, 1].to(depth_feat.dtype)
    x_rel = ((xs[None, None, :] - px[:, None, None]) / radius_px).expand(p, h, w)
    y_rel = ((ys[None, :, None] - py[:, None, None]) / radius_px).expand(p, h, w)
    cols = torch.floor(px / stride).long().clamp(0, w - 1)
    rows = torch.floor(py / stride).long().clamp(0, h - 1)
    maps = [x_rel, y_rel]
    d = depth_feat[batch_index]
    if variant in ("rel+ddist", "rel+ddist+f25d", "rel+dsim"):
        d_p = depth_feat[batch_index, rows, cols]
        diff = d - d_p[:, None, None]
        if variant in ("rel+ddist", "rel+ddist+f25d"):
            d_dist = alpha * diff
            maps.append(d_dist)
            if variant == "rel+ddist+f25d":
                maps.append(torch.sqrt(x_rel ** 2 + y_rel ** 2 + d_dist ** 2))
        else:
            maps.append(torch.exp(beta * diff.abs()) - 1.0)
    elif variant == "rel+hha":
        hha = hha_channels_torch(depth_feat, stride, depth_min_m, depth_max_m, focal_px)[batch_index]
        at_p = hha[torch.arange(p), :, rows, cols]
        maps += [alpha * (hha[:, c] - at_p[:, c, None, None]) for c in range(3)]
    return torch.stack(maps, dim=1).clamp(-1.0, 1.0)


AXIS_CHANNELS = 2


def axis_maps(shape, point_xy, theta_rad: float, *, stride: int, radius_px: float) -> np.ndarray:
    """The grasp-axis maps (2, h, w) float32 of a point proposal with closing direction ``theta_rad``."""
    h, w = shape
    xs = np.arange(w, dtype=np.float64) * stride + (stride - 1) / 2.0
    ys = np.arange(h, dtype=np.float64) * stride + (stride - 1) / 2.0
    dx = xs[None, :] - float(point_xy[0])
    dy = ys[:, None] - float(point_xy[1])
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    across = np.abs(dx * c - dy * s) / radius_px
    along = np.abs(dx * s + dy * c) / radius_px
    return np.clip(np.stack([across, along]), 0.0, 1.0).astype(np.float32)


def axis_maps_torch(shape, points_xy: torch.Tensor, thetas_rad: torch.Tensor, *, stride: int,
                    radius_px: float) -> torch.Tensor:
    """:func:`axis_maps` for P proposals (P, 2) with angles (P,): (P, 2, h, w)."""
    h, w = shape
    xs = torch.arange(w, dtype=torch.float32) * stride + (stride - 1) / 2.0
    ys = torch.arange(h, dtype=torch.float32) * stride + (stride - 1) / 2.0
    dx = xs[None, None, :] - points_xy[:, 0, None, None].float()
    dy = ys[None, :, None] - points_xy[:, 1, None, None].float()
    c, s = torch.cos(thetas_rad.float())[:, None, None], torch.sin(thetas_rad.float())[:, None, None]
    across = (dx * c - dy * s).abs() / radius_px
    along = (dx * s + dy * c).abs() / radius_px
    return torch.stack([across, along], dim=1).clamp(0.0, 1.0)


def instance_channels(instance_cfg: dict) -> int:
    """Channels of the instance head's coord_maps input: the variant's maps plus the axis maps."""
    return num_channels(instance_cfg["coordconv"]) + (AXIS_CHANNELS if instance_cfg.get("axis_maps") else 0)


def maps_from_config(depth_feat_np: np.ndarray, point_xy, instance_cfg: dict, stride: int) -> np.ndarray:
    """:func:`coordconv_maps` with the parameters of an ``instance`` config section."""
    return coordconv_maps(depth_feat_np, point_xy, variant=instance_cfg["coordconv"], stride=stride,
                          radius_px=instance_cfg["radius_px"], alpha=instance_cfg["alpha"],
                          beta=instance_cfg["beta"], depth_min_m=instance_cfg["depth_min_m"],
                          depth_max_m=instance_cfg["depth_max_m"], focal_px=instance_cfg["focal_px"])


def maps_from_config_torch(depth_feat: torch.Tensor, points_xy: torch.Tensor, batch_index: torch.Tensor,
                           instance_cfg: dict, stride: int) -> torch.Tensor:
    return coordconv_maps_torch(depth_feat, points_xy, batch_index, variant=instance_cfg["coordconv"],
                                stride=stride, radius_px=instance_cfg["radius_px"], alpha=instance_cfg["alpha"],
                                beta=instance_cfg["beta"], depth_min_m=instance_cfg["depth_min_m"],
                                depth_max_m=instance_cfg["depth_max_m"], focal_px=instance_cfg["focal_px"])
