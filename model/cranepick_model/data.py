"""From dataset items to network inputs and targets: resizing, augmentation, point proposals, collation.

A dataset item (``cranepick_model.datasets`` or :mod:`synthetic`) is a dict with ``rgb`` (H0, W0, 3)
uint8 BGR, ``depth`` (H0, W0) float32 metres (NaN invalid), ``instances`` (H0, W0) int32 (0 background),
``grasps`` (N, 5) float32 (x, y, w, h, theta_deg) and ``name``.

:func:`prepare` warps image, depth, instances and grasps together with one affine map from the
original image to the network input: the resize to (W, H) (half-pixel centres, as cv2.resize) and, in
training, a rotation by a random angle in [0, rotation_deg) about the image centre and a translation of
up to ``translate_px`` original pixels in x and y (paper §5: 0-360 deg, 50 px).
"""

from __future__ import annotations


import math

import cv2
import numpy as np
import torch

from . import geometry

MIN_INSTANCE_PIXELS = 8


def normalise_image(bgr_input: np.ndarray, mean_bgr, std_bgr) -> np.ndarray:
    """(H, W, 3) uint8 BGR at input size -> (3, H, W) float32 ``(pixel / 255 - mean) / std``."""
    x = bgr_input.astype(np.float32) / 255.0
    x = (x - np.asarray(mean_bgr, np.float32)) / np.asarray(std_bgr, np.float32)
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def input_affine(orig_size, input_size, angle_deg: float = 0.0, shift_px=(0.0, 0.0)) -> np.ndarray:
    """2x3 map from original pixels to input pixels: resize (half-pixel centres), then rotation by
    ``angle_deg`` counter-clockwise on screen about the input centre, then ``shift_px`` (original
    pixels, scaled)."""
    (h0, w0), (h, w) = orig_size, input_size
    sx, sy = w / w0, h / h0
    scale = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1]], np.float64)
    rot = np.vstack([cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), angle_deg, 1.0), [0, 0, 1]])
    shift = np.array([[1, 0, shift_px[0] * sx], [0, 1, shift_px[1] * sy], [0, 0, 1]], np.float64)
    return (shift @ rot @ scale)[:2]


def transform_grasps(grasps: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """Grasps (N, 5) mapped by a 2x3 affine map (through their corners)."""
    if len(grasps) == 0:
        return np.zeros((0, 5), np.float32)
    corners = geometry.grasp_corners(grasps)
    mapped = corners @ affine[:, :2].T + affine[:, 2]
    return geometry.grasps_from_corners(mapped).astype(np.float32)


def grasp_object_ids(grasps: np.ndarray, instances: np.ndarray) -> np.ndarray:
    """Instance id under each grasp centre (0 where the centre is off every object or the image)."""
    if len(grasps) == 0:
        return np.zeros((0,), np.int64)
    h, w = instances.shape
    cols = np.round(grasps[:, 0]).astype(np.int64)
    rows = np.round(grasps[:, 1]).astype(np.int64)
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    ids = np.zeros(len(grasps), np.int64)
    ids[inside] = instances[rows[inside], cols[inside]]
    return ids


def prepare(item: dict, cfg: dict, rng: np.random.Generator | None = None) -> dict:
    """Network input and targets of one item; ``rng`` given: training augmentation and point proposals."""
    h, w = cfg["input"]["height"], cfg["input"]["width"]
    rgb, depth, instances = item["rgb"], item["depth"], item["instances"]
    angle, shift = 0.0, (0.0, 0.0)
    if rng is not None:
        tr = cfg["train"]
        angle = float(rng.uniform(0.0, tr["rotation_deg"])) if tr["rotation_deg"] > 0 else 0.0
        shift = tuple(rng.uniform(-tr["translate_px"], tr["translate_px"], 2)) if tr["translate_px"] > 0 else (0.0, 0.0)
    affine = input_affine(rgb.shape[:2], (h, w), angle, shift)
    rgb_in = cv2.warpAffine(rgb, affine, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    depth_in = cv2.warpAffine(depth.astype(np.float32), affine, (w, h), flags=cv2.INTER_NEAREST,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
    inst_in = cv2.warpAffine(instances.astype(np.float32), affine, (w, h), flags=cv2.INTER_NEAREST,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.int64)
    grasps = np.asarray(item["grasps"], np.float32).reshape(-1, 5)
    g_in = transform_grasps(grasps, affine)
    if len(g_in):
        inside = (g_in[:, 0] >= 0) & (g_in[:, 0] < w) & (g_in[:, 1] >= 0) & (g_in[:, 1] < h)
        g_in = g_in[inside]
    sample = {
        "image": normalise_image(rgb_in, cfg["input"]["mean_bgr"], cfg["input"]["std_bgr"]),
        "depth": depth_in,
        "instances": inst_in,
        "grasps": g_in,
    }
    if rng is not None:
        sample["points"], sample["point_ids"] = sample_point_proposals(inst_in, cfg["instance"]["proposals_per_image"], rng)
        jitter = np.deg2rad(cfg["instance"]["axis_jitter_deg"])
        sample["point_thetas"] = np.array([(closing_direction(inst_in == obj) + rng.uniform(-jitter, jitter)) % np.pi
                                           for obj in sample["point_ids"]], np.float32)
    return sample


def closing_direction(mask: np.ndarray) -> float:
    """The grasp-convention angle (rad, [0, pi), counter-clockwise on screen from +x) of the direction
    across an elongated mask: its principal axis turned by 90 deg. What a grasp on a log closes along;
    the training stand-in for the grasp angle the axis maps take at inference."""
    rows, cols = np.nonzero(mask)
    if len(rows) < 2:
        return 0.0
    pts = np.stack([cols, rows]).astype(np.float64)
    cov = np.cov(pts)
    evals, evecs = np.linalg.eigh(cov)
    ex, ey = evecs[:, int(np.argmax(evals))]
    axis = math.atan2(-ey, ex)  # y down in pixels: screen angle flips the sign of y
    return (axis + math.pi / 2.0) % math.pi


def sample_point_proposals(instances: np.ndarray, count: int, rng: np.random.Generator):
    """``count`` points (x, y) in input pixels, each on a random visible instance (with replacement),
    at a random pixel of it; and the instance ids. None visible: empty arrays."""
    ids, sizes = np.unique(instances[instances > 0], return_counts=True)
    ids = ids[sizes >= MIN_INSTANCE_PIXELS]
    if len(ids) == 0:
        return np.zeros((0, 2), np.float32), np.zeros((0,), np.int64)
    chosen = rng.choice(ids, size=count, replace=True)
    points = np.zeros((count, 2), np.float32)
    for i, obj in enumerate(chosen):
        rows, cols = np.nonzero(instances == obj)
        j = rng.integers(len(rows))
        points[i] = (cols[j], rows[j])
    return points, chosen.astype(np.int64)


def collate(samples: list[dict]) -> dict:
    """Batch of prepared training samples (see :func:`prepare`), in the layout CranePickNet.losses reads."""
    from .roi_head import grasp_boxes_and_labels

    batch = {
        "image": torch.from_numpy(np.stack([s["image"] for s in samples])),
        "depth": torch.from_numpy(np.stack([s["depth"] for s in samples])),
        "semantic": torch.from_numpy(np.stack([(s["instances"] > 0).astype(np.int64) for s in samples])),
    }
    boxes, labels, points, point_batch, thetas, masks = [], [], [], [], [], []
    for b, s in enumerate(samples):
        bx, lb = grasp_boxes_and_labels(torch.from_numpy(s["grasps"]))
        boxes.append(bx)
        labels.append(lb)
        pts = s.get("points", np.zeros((0, 2), np.float32))
        points.append(torch.from_numpy(pts))
        point_batch.append(torch.full((len(pts),), b, dtype=torch.int64))
        thetas.append(torch.from_numpy(s.get("point_thetas", np.zeros((len(pts),), np.float32))))
        for obj in s.get("point_ids", []):
            masks.append(torch.from_numpy(s["instances"] == obj))
    h, w = batch["image"].shape[2:]
    batch.update(gt_boxes=boxes, gt_labels=labels, points=torch.cat(points), point_batch=torch.cat(point_batch),
                 point_thetas=torch.cat(thetas),
                 point_masks=torch.stack(masks).float() if masks else torch.zeros((0, h, w)))
    return batch


