"""Mask refinement at camera resolution: a point head over the instance head's coarse masks.

The instance head decides on a grid of stride 4 input pixels (96 x 72 for the 384 x 288 input, 6.7
camera pixels a cell), while the logs are 15-25 camera pixels across; a perfect mask pushed through
that grid scores only 0.93 (``evaluate --breakdown``). The refiner decides again, pixel by pixel at
camera resolution, on the pixels near each coarse mask (PointRend's idea, Kirillov et al. 2020, in a
form this project's 2 cores can afford):

* once per frame, ``RefineFeatures`` computes two small feature maps: ``fine`` (stride 2) from the
  network's input image and its depth, and ``context`` (stride 4), a 1x1 reduction of the trunk's
  segmentation features;
* per mask, the points are the camera pixels of the coarse mask grown by ``band_px``; each point gets
  a feature vector (:data:`POINT_CHANNELS`): the coarse logit there, the two maps there and their
  difference from the maps at the grasp centre, the pixel's colour, its depth relative to the depth at
  the grasp centre, whether it has depth, and its distance across and along the grasp; a point MLP
  (``PointHead``, 1x1 convolutions) adds a correction to the coarse logit. The rest of the image keeps
  the coarse decision (background);
* with ``foreground`` (a second point head, ``fg_head``, trained after the first on its frozen maps:
  ``train_refine train-fg``), the fore-/background decision too: the points are the camera pixels
  whose coarse foreground logit (``sem[1] - sem[0]`` resized to the camera) lies within
  ``fg_max_abs_logit`` of zero, each with the coarse logit, the two maps there, its colour, its
  normalised depth and whether it has depth (:data:`FG_RAW_CHANNELS`); the head corrects that logit.

Sampling follows cv2.resize's half-pixel convention: a camera pixel (x, y) lies at normalised
``((x + 0.5) / W0 * 2 - 1, (y + 0.5) / H0 * 2 - 1)`` of any map that covers the whole image, and maps
are read bilinearly with clamped borders (``grid_sample(align_corners=False, padding_mode="border")``),
which is what cv2.resize(INTER_LINEAR) of the coarse logits gives.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import torch
from torch import nn
import torch.nn.functional as F

DEFAULTS = {"fine_channels": 16, "context_channels": 16, "seg_channels": 128, "hidden": 32, "band_px": 7,
            "depth_min_m": 1.0, "depth_max_m": 2.0, "radius_px": 160.0, "fine_input": "network",
            "foreground": False, "fg_max_abs_logit": 4.0, "fg_hidden": 32, "fg_patch_px": 0}
# Where ``fine`` is computed from: "network", the trunk's input (384 x 288: fine at 192 x 144, 3.3 camera
# pixels a cell; what ships and what the C++ runtime runs), or "camera", the camera image and depth at
# camera resolution (fine at 320 x 240, 2 pixels a cell; an experiment of 2026-12-23 that only the
# Python pipeline runs: refine_export refuses it).
FINE_INPUTS = ("network", "camera")
RAW_CHANNELS = 7  # colour (3), relative depth, has depth, across, along
FG_RAW_CHANNELS = 5  # colour (3), normalised depth, has depth


def point_channels(cfg: dict) -> int:
    return 1 + 2 * cfg["fine_channels"] + 2 * cfg["context_channels"] + RAW_CHANNELS


def fg_offsets(cfg: dict) -> list[tuple[int, int]]:
    """(dy, dx) of the camera pixels whose raw features a foreground point takes: itself, or with
    ``fg_patch_px`` = d > 0 the 3x3 pixels d apart about it, row by row (clamped at the image's edge)."""
    d = int(cfg.get("fg_patch_px", 0))
    return [(0, 0)] if d == 0 else [(dy, dx) for dy in (-d, 0, d) for dx in (-d, 0, d)]


def fg_point_channels(cfg: dict) -> int:
    return 1 + cfg["fine_channels"] + cfg["context_channels"] + FG_RAW_CHANNELS * len(fg_offsets(cfg))


class RefineFeatures(nn.Module):
    """(image (B,3,H,W) normalised, depth (B,2,H,W) [normalised depth, has depth], seg features
    (B,Cs,H/4,W/4)) -> fine (B,Cf,H/2,W/2), context (B,Cc,H/4,W/4)."""

    def __init__(self, cfg: dict):
        super().__init__()
        c = cfg["fine_channels"]
        self.fine = nn.Sequential(nn.Conv2d(5, c, 3, stride=2, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(c, c, 3, padding=2, dilation=2), nn.ReLU(inplace=True),
                                  nn.Conv2d(c, c, 3, padding=1))
        self.context = nn.Conv2d(cfg["seg_channels"], cfg["context_channels"], 1)

    def forward(self, image, depth, seg_features):
        return self.fine(torch.cat([image, depth], dim=1)), self.context(seg_features)


class PointHead(nn.Module):
    """Point features (1, K, N, 1) -> logit correction (1, 1, N, 1); the last layer starts at zero, so
    an untrained head leaves the coarse mask as it is."""

    def __init__(self, k: int, h: int):
        super().__init__()
        self.mlp = nn.Sequential(nn.Conv2d(k, h, 1), nn.ReLU(inplace=True), nn.Conv2d(h, h, 1), nn.ReLU(inplace=True),
                                 nn.Conv2d(h, 1, 1))
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def forward(self, x):
        return self.mlp(x)


class Refiner(nn.Module):
    def __init__(self, cfg: dict | None = None):
        super().__init__()
        self.cfg = dict(DEFAULTS, **(cfg or {}))
        if self.cfg["fine_input"] not in FINE_INPUTS:
            raise ValueError(f"refiner: fine_input must be one of {FINE_INPUTS}, not {self.cfg['fine_input']!r}")
        self.features = RefineFeatures(self.cfg)
        self.head = PointHead(point_channels(self.cfg), self.cfg["hidden"])
        if self.cfg["foreground"]:
            self.fg_head = PointHead(fg_point_channels(self.cfg), self.cfg["fg_hidden"])


def depth_channels(depth_m: np.ndarray, depth_min_m: float, depth_max_m: float) -> np.ndarray:
    """(H, W) metres (NaN, inf or <= 0 invalid) -> (2, H, W): clip((z - min) / (max - min), 0, 1) with
    1 where invalid, and 1/0 for has depth."""
    valid = np.isfinite(depth_m) & (depth_m > 0)
    norm = np.clip((np.where(valid, depth_m, depth_max_m) - depth_min_m) / (depth_max_m - depth_min_m), 0, 1)
    return np.stack([norm, valid]).astype(np.float32)


def coarse_at_camera(logits: np.ndarray, camera_size) -> np.ndarray:
    """The coarse logits (h, w) bilinearly at camera resolution (H0, W0), as the pipeline always did."""
    h0, w0 = camera_size
    return cv2.resize(np.ascontiguousarray(logits, np.float32), (w0, h0), interpolation=cv2.INTER_LINEAR)


def band_points(coarse_camera: np.ndarray, band_px: int, max_abs_logit: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the camera pixels of the coarse mask (logit > 0) grown by ``band_px``; with
    ``max_abs_logit`` > 0 only those whose coarse logit is nearer zero than that (the rest keep the
    coarse decision: the refiner almost never overturns a confident one, docs/model.md)."""
    mask = (coarse_camera > 0).astype(np.uint8)
    if band_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band_px + 1, 2 * band_px + 1))
        mask = cv2.dilate(mask, kernel)
    if max_abs_logit > 0:
        mask &= (np.abs(coarse_camera) < max_abs_logit).astype(np.uint8)
    rows, cols = np.nonzero(mask)
    return rows, cols


def centre_depth(depth_m: np.ndarray, x: float, y: float, half: int = 3) -> float:
    """Median valid depth in the (2 half + 1)^2 window about the pixel nearest (x, y) (halves to even);
    NaN where none, also where the window lies wholly beyond the image (the grasp re-ranking reads
    there: rerank.py)."""
    h, w = depth_m.shape
    c, r = int(round(x)), int(round(y))
    # each stop clamped at 0 too: a negative one would count from the far end
    win = depth_m[max(r - half, 0):max(min(r + half + 1, h), 0), max(c - half, 0):max(min(c + half + 1, w), 0)]
    valid = win[np.isfinite(win) & (win > 0)]
    return float(np.median(valid)) if valid.size else float("nan")


def raw_point_features(bgr: np.ndarray, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                       grasp: np.ndarray, cfg: dict) -> np.ndarray:
    """(N, RAW_CHANNELS) float32 of camera pixels (rows, cols) for a mask at ``grasp`` (camera pixels,
    x, y, w, h, theta_deg): colour / 255 - 0.5, depth minus the grasp centre's in decimetres (clamped to
    +-3; 0 where either is missing), has depth, |across| and |along| the grasp over ``radius_px``."""
    colour = bgr[rows, cols].astype(np.float32) / 255.0 - 0.5
    z = depth_m[rows, cols].astype(np.float64)
    has = np.isfinite(z) & (z > 0)
    zc = centre_depth(depth_m, float(grasp[0]), float(grasp[1]))
    rel = np.zeros(len(rows), np.float64)
    if math.isfinite(zc):
        rel = np.where(has, np.clip((np.where(has, z, zc) - zc) * 10.0, -3.0, 3.0), 0.0)
    t = math.radians(float(grasp[4]))
    c, s = math.cos(t), math.sin(t)
    dx, dy = cols - float(grasp[0]), rows - float(grasp[1])
    across = np.clip(np.abs(dx * c - dy * s) / cfg["radius_px"], 0, 1.5)
    along = np.clip(np.abs(dx * s + dy * c) / cfg["radius_px"], 0, 1.5)
    return np.concatenate([colour, np.stack([rel, has, across, along], 1)], 1).astype(np.float32)


def normalised_xy(cols, rows, camera_size) -> torch.Tensor:
    """Camera pixels -> grid_sample coordinates (N, 2) (half-pixel centres)."""
    h0, w0 = camera_size
    x = (torch.as_tensor(cols, dtype=torch.float32) + 0.5) / w0 * 2 - 1
    y = (torch.as_tensor(rows, dtype=torch.float32) + 0.5) / h0 * 2 - 1
    return torch.stack([x, y], 1)


def sample(feature: torch.Tensor, xy: torch.Tensor) -> torch.Tensor:
    """(C, h, w) map at normalised points (N, 2) -> (N, C), bilinear with clamped borders."""
    out = F.grid_sample(feature[None], xy[None, None], mode="bilinear", padding_mode="border", align_corners=False)
    return out[0, :, 0].t()


def point_features(fine: torch.Tensor, context: torch.Tensor, coarse: np.ndarray, raw: np.ndarray,
                   xy: torch.Tensor, centre_xy: torch.Tensor) -> torch.Tensor:
    """(N, K) features of N points of one mask; ``fine`` (Cf, h, w) and ``context`` (Cc, h, w) of its frame,
    ``coarse`` (N,) coarse logits at the points, ``raw`` (N, RAW_CHANNELS)."""
    f, fc = sample(fine, xy), sample(fine, centre_xy[None])
    g, gc = sample(context, xy), sample(context, centre_xy[None])
    return torch.cat([torch.as_tensor(coarse, dtype=torch.float32)[:, None], f, f - fc, g, g - gc,
                      torch.as_tensor(raw)], 1)


def refine_logits(refiner: Refiner, fine, context, coarse, raw, xy, centre_xy) -> torch.Tensor:
    """Refined logits (N,) = coarse + the point head's correction."""
    x = point_features(fine, context, coarse, raw, xy, centre_xy)
    delta = refiner.head(x.t()[None, :, :, None])[0, 0, :, 0]
    return x[:, 0] + delta


def mask_points(fine, context, logits: np.ndarray, grasp: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray,
                cfg: dict, max_abs_logit: float = 0.0):
    """One mask's coarse logits at camera size, and the points the refiner decides again with their
    features: (coarse (H0, W0), rows, cols, x (N, K)); x is None where there are no points."""
    size = bgr.shape[:2]
    coarse = coarse_at_camera(logits, size)
    rows, cols = band_points(coarse, cfg["band_px"], max_abs_logit)
    if len(rows) == 0:
        return coarse, rows, cols, None
    raw = raw_point_features(bgr, depth_m, rows, cols, grasp, cfg)
    xy = normalised_xy(cols, rows, size)
    centre = normalised_xy([float(grasp[0])], [float(grasp[1])], size)[0]
    return coarse, rows, cols, point_features(fine, context, coarse[rows, cols], raw, xy, centre)


def refined_mask(state, logits, grasp, bgr, depth_m, cfg: dict, max_abs_logit: float, correction) -> np.ndarray:
    """The mask (H0, W0) bool: coarse logit + ``correction(x)`` (the point head's (N,) output on the
    features x (N, K)) > 0 at the points decided again, the coarse decision elsewhere."""
    fine, context = state
    coarse, rows, cols, x = mask_points(fine, context, logits, grasp, bgr, depth_m, cfg, max_abs_logit)
    out = coarse > 0  # what the refiner does not decide again stays as it was
    if x is not None:
        out[rows, cols] = (x[:, 0].numpy() + correction(x)) > 0
    return out


def fg_points(coarse_fg_camera: np.ndarray, max_abs_logit: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the camera pixels whose coarse foreground logit lies within
    ``max_abs_logit`` of zero (the only ones the foreground head decides again)."""
    return np.nonzero(np.abs(coarse_fg_camera) < max_abs_logit)


def fg_raw_point_features(bgr: np.ndarray, depth_m: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                          cfg: dict) -> np.ndarray:
    """(N, FG_RAW_CHANNELS x offsets) float32: per :func:`fg_offsets` pixel, colour / 255 - 0.5 (B, G, R),
    then :func:`depth_channels` there (normalised depth, 1 where missing; has depth)."""
    h, w = bgr.shape[:2]
    parts = []
    for dy, dx in fg_offsets(cfg):
        r, c = np.clip(rows + dy, 0, h - 1), np.clip(cols + dx, 0, w - 1)
        parts.append(bgr[r, c].astype(np.float32) / 255.0 - 0.5)
        parts.append(depth_channels(depth_m[r, c][None], cfg["depth_min_m"], cfg["depth_max_m"])[:, 0].T)
    return np.concatenate(parts, 1).astype(np.float32)


def fg_point_features(fine: torch.Tensor, context: torch.Tensor, coarse: np.ndarray, raw: np.ndarray,
                      xy: torch.Tensor) -> torch.Tensor:
    """(N, Kf) foreground features of N points: coarse logit, fine, context, the raw ones."""
    return torch.cat([torch.as_tensor(coarse, dtype=torch.float32)[:, None], sample(fine, xy), sample(context, xy),
                      torch.as_tensor(raw)], 1)


def fg_features_at(fine, context, coarse_fg_camera: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray, cfg: dict):
    """The points the foreground head decides again and their features: (rows, cols, x (N, Kf)); x is
    None where there are none."""
    rows, cols = fg_points(coarse_fg_camera, cfg["fg_max_abs_logit"])
    if len(rows) == 0:
        return rows, cols, None
    raw = fg_raw_point_features(bgr, depth_m, rows, cols, cfg)
    xy = normalised_xy(cols, rows, bgr.shape[:2])
    return rows, cols, fg_point_features(fine, context, coarse_fg_camera[rows, cols], raw, xy)


def refined_foreground(state, coarse_fg_camera: np.ndarray, bgr, depth_m, cfg: dict, correction) -> np.ndarray:
    """The foreground (H0, W0) bool: coarse logit + ``correction(x)`` > 0 where the head decides
    again, the coarse decision elsewhere."""
    fine, context = state
    rows, cols, x = fg_features_at(fine, context, coarse_fg_camera, bgr, depth_m, cfg)
    out = coarse_fg_camera > 0
    if x is not None:
        out[rows, cols] = (x[:, 0].numpy() + correction(x)) > 0
    return out


class TorchRefiner:
    """What :class:`runtime.Pipeline` calls: ``frame(image_blob, depth_input, seg_features)`` once per
    frame, then ``mask(state, logits, grasp, bgr, depth_m)`` per mask -> bool (H0, W0). Its twin over
    the exported graphs is :class:`runtime.OnnxRefiner`."""

    def __init__(self, refiner: Refiner, max_abs_logit: float = 0.0):
        self.refiner = refiner.eval()
        self.cfg = refiner.cfg
        self.max_abs_logit = max_abs_logit  # 0: every band point decided again

    @torch.no_grad()
    def frame(self, image_blob: np.ndarray, depth_input_m: np.ndarray, seg_features: np.ndarray):
        d = depth_channels(depth_input_m, self.cfg["depth_min_m"], self.cfg["depth_max_m"])[None]
        fine, context = self.refiner.features(torch.from_numpy(image_blob), torch.from_numpy(d),
                                              torch.from_numpy(seg_features))
        return fine[0], context[0]

    @torch.no_grad()
    def mask(self, state, logits: np.ndarray, grasp: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        def correction(x):
            return self.refiner.head(x.t()[None, :, :, None])[0, 0, :, 0].numpy()

        return refined_mask(state, logits, grasp, bgr, depth_m, self.cfg, self.max_abs_logit, correction)

    @property
    def has_foreground(self) -> bool:
        return bool(self.cfg["foreground"])

    @torch.no_grad()
    def foreground(self, state, coarse_fg_camera: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        def correction(x):
            return self.refiner.fg_head(x.t()[None, :, :, None])[0, 0, :, 0].numpy()

        return refined_foreground(state, coarse_fg_camera, bgr, depth_m, self.cfg, correction)


def save(refiner: Refiner, path: str, **extra) -> None:
    torch.save(dict(extra, cfg=refiner.cfg, model=refiner.state_dict()), path)


def load(path: str) -> Refiner:
    state = torch.load(path, map_location="cpu")
    if not isinstance(state, dict) or "cfg" not in state or "model" not in state:
        raise ValueError(f"{path}: not a refiner checkpoint (needs 'cfg' and 'model')")
    r = Refiner(state["cfg"])
    r.load_state_dict(state["model"])
    return r.eval()
