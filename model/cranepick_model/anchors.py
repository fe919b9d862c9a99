"""Grasp-shaped anchors on the FPN levels.

For FPN level k (stride ``s = 2**k``) with sizes ``S`` and aspect ratios ``A`` (height / width), the
anchors of one feature cell (row i, column j) are centred on ``(j*s, i*s)`` (input pixels) and
ordered size-major: for each size, for each ratio, ``w = size / sqrt(ratio)``, ``h = size * sqrt(ratio)``,
rounded to whole pixels as in Detectron (``round(±w/2)``, ``round(±h/2)``). The level's anchors are
ordered (row, column, anchor), which is also how the RPN outputs ``(1, A, H, W)`` are flattened
after a permute to (H, W, A). The C++ runtime builds the same grid from the manifest.
"""

from __future__ import annotations

import math

import torch


def cell_anchors(sizes, aspect_ratios) -> torch.Tensor:
    """(A, 4) anchors (x1, y1, x2, y2) centred on the origin; A = len(sizes) * len(aspect_ratios)."""
    rows = []
    for size in sizes:
        for ratio in aspect_ratios:
            w = size / math.sqrt(ratio)
            h = size * math.sqrt(ratio)
            rows.append([round(-w / 2), round(-h / 2), round(w / 2), round(h / 2)])
    return torch.tensor(rows, dtype=torch.float32)


def grid_anchors(sizes, aspect_ratios, stride: int, height: int, width: int) -> torch.Tensor:
    """(height * width * A, 4) anchors of one level, ordered (row, column, anchor)."""
    base = cell_anchors(sizes, aspect_ratios)
    shifts_x = torch.arange(width, dtype=torch.float32) * stride
    shifts_y = torch.arange(height, dtype=torch.float32) * stride
    sy, sx = torch.meshgrid(shifts_y, shifts_x, indexing="ij")
    shifts = torch.stack([sx, sy, sx, sy], dim=-1).reshape(-1, 1, 4)
    return (shifts + base[None]).reshape(-1, 4)


class AnchorGenerator:
    """Anchors for all RPN levels of an input of fixed size, built once and cached."""

    def __init__(self, *, levels, sizes, aspect_ratios):
        self.levels = list(levels)
        self.sizes = [list(s) for s in sizes]
        self.aspect_ratios = list(aspect_ratios)
        self._cache: dict[tuple, list[torch.Tensor]] = {}

    @property
    def num_anchors_per_cell(self) -> int:
        return len(self.sizes[0]) * len(self.aspect_ratios)

    def __call__(self, feature_shapes) -> list[torch.Tensor]:
        """``feature_shapes``: [(H, W)] per level; returns one (H*W*A, 4) tensor per level."""
        key = tuple(tuple(s) for s in feature_shapes)
        if key not in self._cache:
            self._cache[key] = [grid_anchors(sizes, self.aspect_ratios, 2 ** level, h, w)
                                for level, sizes, (h, w) in zip(self.levels, self.sizes, feature_shapes)]
        return self._cache[key]
