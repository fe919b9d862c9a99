"""Grasp rectangles in the DESIGN.md §3 convention and the geometry the metrics need.

A grasp is ``(x, y, w, h, theta_deg)``: centre in pixels (x = column, y = row), ``w`` the opening
width along the closing direction, ``h`` the jaw width, ``theta`` the angle of the closing direction
from the image +x axis, counter-clockwise as seen on screen (image y points down), in [0, 180).
The network classifies theta into ``NUM_BINS`` bins of ``BIN_DEG`` degrees; bin k covers
[10k, 10k + 10) and stands for its mean 10k + 5.
"""

from __future__ import annotations

import numpy as np

NUM_BINS = 18
BIN_DEG = 180.0 / NUM_BINS


def angle_to_bin(theta_deg):
    """Orientation bin index in [0, NUM_BINS) of angles in degrees (any range; wrapped by 180)."""
    t = np.mod(np.asarray(theta_deg, dtype=np.float64), 180.0)
    return np.minimum((t // BIN_DEG).astype(np.int64), NUM_BINS - 1)


def bin_to_angle(bin_index):
    """The angle in degrees a bin stands for (its mean)."""
    return np.asarray(bin_index, dtype=np.float64) * BIN_DEG + BIN_DEG / 2.0


def angle_difference_deg(a, b):
    """Smallest difference between two undirected line angles in degrees, in [0, 90]."""
    d = np.abs(np.mod(np.asarray(a, np.float64) - np.asarray(b, np.float64), 180.0))
    return np.minimum(d, 180.0 - d)


def closing_direction(theta_deg):
    """Unit vector (dx, dy) in image pixels of the closing direction; screen CCW, y down."""
    t = np.deg2rad(np.asarray(theta_deg, np.float64))
    return np.stack([np.cos(t), -np.sin(t)], axis=-1)


def grasp_corners(grasps) -> np.ndarray:
    """Corners (N, 4, 2) of grasps (N, 5): consecutive corners, jaw edges first-second and third-fourth
    run along the closing direction."""
    g = np.asarray(grasps, np.float64).reshape(-1, 5)
    c = g[:, None, :2]
    u = closing_direction(g[:, 4])[:, None, :]
    v = np.stack([u[..., 1], -u[..., 0]], axis=-1)  # u turned 90 deg counter-clockwise on screen
    hw, hh = g[:, 2, None, None] / 2.0, g[:, 3, None, None] / 2.0
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64)
    return c + signs[None, :, 0:1] * hw * u + signs[None, :, 1:2] * hh * v


def grasps_from_corners(corners) -> np.ndarray:
    """Inverse of :func:`grasp_corners` for rectangles given as (N, 4, 2) corners in that order."""
    p = np.asarray(corners, np.float64).reshape(-1, 4, 2)
    centre = p.mean(axis=1)
    edge_w = p[:, 1] - p[:, 0]
    edge_h = p[:, 3] - p[:, 0]
    w = np.linalg.norm(edge_w, axis=1)
    h = np.linalg.norm(edge_h, axis=1)
    theta = np.mod(np.rad2deg(np.arctan2(-edge_w[:, 1], edge_w[:, 0])), 180.0)
    return np.stack([centre[:, 0], centre[:, 1], w, h, theta], axis=1)


def _clip_polygon(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman clipping of a polygon by a convex polygon (both (K, 2), same winding)."""
    area_sign = np.sign(_signed_area(clip)) or 1.0
    output = subject
    n = len(clip)
    for i in range(n):
        if len(output) == 0:
            break
        a, b = clip[i], clip[(i + 1) % n]
        edge = b - a

        def inside(p):
            return area_sign * (edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0])) >= -1e-12

        result = []
        for j in range(len(output)):
            cur, prev = output[j], output[j - 1]
            cur_in, prev_in = inside(cur), inside(prev)
            if cur_in != prev_in:
                d = cur - prev
                denom = edge[0] * d[1] - edge[1] * d[0]
                if abs(denom) > 1e-15:
                    t = (edge[0] * (a[1] - prev[1]) - edge[1] * (a[0] - prev[0])) / denom
                    result.append(prev + t * d)
            if cur_in:
                result.append(cur)
        output = np.array(result, np.float64).reshape(-1, 2)
    return output


def _signed_area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def rotated_iou(grasp_a, grasp_b) -> float:
    """Intersection over union of two rotated grasp rectangles (x, y, w, h, theta_deg)."""
    pa = grasp_corners(grasp_a)[0]
    pb = grasp_corners(grasp_b)[0]
    area_a, area_b = abs(_signed_area(pa)), abs(_signed_area(pb))
    if area_a <= 0 or area_b <= 0:
        return 0.0
    inter = abs(_signed_area(_clip_polygon(pa, pb)))
    union = area_a + area_b - inter
    return float(inter / union) if union > 0 else 0.0


def axis_aligned_boxes(grasps) -> np.ndarray:
    """The unrotated (x1, y1, x2, y2) boxes of grasps: the w x h rectangle about the centre.

    The grasp branch regresses these boxes and classifies theta separately (paper §4.1)."""
    g = np.asarray(grasps, np.float64).reshape(-1, 5)
    return np.stack([g[:, 0] - g[:, 2] / 2, g[:, 1] - g[:, 3] / 2,
                     g[:, 0] + g[:, 2] / 2, g[:, 1] + g[:, 3] / 2], axis=1)
