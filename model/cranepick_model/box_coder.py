"""Box coding (Faster R-CNN parameterisation) between boxes (x1, y1, x2, y2) and deltas.

With weights ``(wx, wy, ww, wh)``, a box with centre (x, y) and size (w, h) relative to a reference
box (xr, yr, wr, hr) is coded as ``dx = wx (x - xr) / wr``, ``dy = wy (y - yr) / hr``,
``dw = ww log(w / wr)``, ``dh = wh log(h / hr)``, where widths are ``x2 - x1`` (no +1).
Decoding clamps ``dw, dh`` to ``log(1000 / 16)`` before the exponential.
"""

from __future__ import annotations

import math

import torch

DELTA_CLAMP = math.log(1000.0 / 16)


class BoxCoder:
    def __init__(self, weights=(1.0, 1.0, 1.0, 1.0)):
        self.weights = tuple(float(w) for w in weights)

    def encode(self, boxes: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
        """Deltas (N, 4) that turn ``reference`` (N, 4) into ``boxes`` (N, 4)."""
        wx, wy, ww, wh = self.weights
        rw = reference[:, 2] - reference[:, 0]
        rh = reference[:, 3] - reference[:, 1]
        rx = reference[:, 0] + 0.5 * rw
        ry = reference[:, 1] + 0.5 * rh
        bw = boxes[:, 2] - boxes[:, 0]
        bh = boxes[:, 3] - boxes[:, 1]
        bx = boxes[:, 0] + 0.5 * bw
        by = boxes[:, 1] + 0.5 * bh
        return torch.stack([wx * (bx - rx) / rw, wy * (by - ry) / rh,
                            ww * torch.log(bw / rw), wh * torch.log(bh / rh)], dim=1)

    def decode(self, deltas: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
        """Boxes (N, 4) from deltas (N, 4) relative to ``reference`` (N, 4)."""
        wx, wy, ww, wh = self.weights
        rw = reference[:, 2] - reference[:, 0]
        rh = reference[:, 3] - reference[:, 1]
        rx = reference[:, 0] + 0.5 * rw
        ry = reference[:, 1] + 0.5 * rh
        dx, dy = deltas[:, 0] / wx, deltas[:, 1] / wy
        dw = (deltas[:, 2] / ww).clamp(max=DELTA_CLAMP)
        dh = (deltas[:, 3] / wh).clamp(max=DELTA_CLAMP)
        cx, cy = dx * rw + rx, dy * rh + ry
        w, h = torch.exp(dw) * rw, torch.exp(dh) * rh
        return torch.stack([cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h], dim=1)


def clip_boxes(boxes: torch.Tensor, height: int, width: int) -> torch.Tensor:
    return torch.stack([boxes[:, 0].clamp(0, width), boxes[:, 1].clamp(0, height),
                        boxes[:, 2].clamp(0, width), boxes[:, 3].clamp(0, height)], dim=1)


def remove_small(boxes: torch.Tensor, min_size: float) -> torch.Tensor:
    """Indices of boxes whose width and height are both at least ``min_size``."""
    keep = ((boxes[:, 2] - boxes[:, 0]) >= min_size) & ((boxes[:, 3] - boxes[:, 1]) >= min_size)
    return torch.nonzero(keep).flatten()
