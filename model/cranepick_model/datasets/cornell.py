"""The Cornell grasping dataset: folders of ``pcd<n>r.png`` (colour), ``pcd<n>.txt`` (point cloud,
PCD v0.7 ASCII with fields x y z ... index, millimetres, index = row * width + column) and
``pcd<n>cpos.txt`` (positive rectangles, four ``x y`` lines each).

Depth is each pixel's range sqrt(x^2 + y^2 + z^2) in metres, as GG-CNN reads it; pixels without a
point, and all of them when ``pcd<n>.txt`` is absent, are NaN. Cornell has no instance masks:
``instances`` is all 0. Rectangles with NaN corners (a few files have them) are skipped with a
:class:`DatasetWarning` naming file and line.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np

from ._files import DatasetFormatError, item, parse_number, read_corner_file, read_image, read_lines

_SUFFIX = "cpos.txt"


def read_cornell_depth(path, shape) -> np.ndarray:
    """(H, W) float32 depth in metres from a Cornell point cloud. Raises DatasetFormatError naming
    file and line for a malformed header or point line, or an index outside the image."""
    height, width = shape
    lines = read_lines(path)
    depth = np.full((height, width), np.nan, np.float32)
    fields = None
    start = None
    for number, line in enumerate(lines, start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        if words[0] == "FIELDS":
            fields = words[1:]
        elif words[0] == "DATA":
            if words[1:] != ["ascii"]:
                raise DatasetFormatError(path, number, "only 'DATA ascii' point clouds can be read")
            start = number
            break
    if start is None:
        raise DatasetFormatError(path, 0, "has no 'DATA ascii' line")
    if fields is None or not {"x", "y", "z", "index"} <= set(fields):
        raise DatasetFormatError(path, 0, "FIELDS must name x, y, z and index")
    ix, iy, iz, ii = (fields.index(f) for f in ("x", "y", "z", "index"))
    for number in range(start + 1, len(lines) + 1):
        words = lines[number - 1].split()
        if not words:
            continue
        if len(words) != len(fields):
            raise DatasetFormatError(path, number, f"expected {len(fields)} values, got {len(words)}")
        x, y, z, index = (parse_number(words[i]) for i in (ix, iy, iz, ii))
        if x is None or y is None or z is None or index is None:
            raise DatasetFormatError(path, number, f"{lines[number - 1]!r} is not a line of numbers")
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            continue
        if not (0 <= index < width * height and index == math.floor(index)):
            raise DatasetFormatError(path, number, f"index {words[ii]} is not a pixel of the {width}x{height} image")
        row, column = divmod(int(index), width)
        depth[row, column] = math.sqrt(x * x + y * y + z * z) / 1000.0
    return depth


class CornellDataset:
    """Sequence of Cornell items, one per ``pcd*cpos.txt`` below ``root`` (sorted by path)."""

    def __init__(self, root):
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise DatasetFormatError(self.root, 0, "is not a directory")
        found = []
        for folder, _, files in os.walk(self.root):
            found += [os.path.join(folder, f) for f in files
                      if f.startswith("pcd") and f.endswith(_SUFFIX) and len(f) > len(_SUFFIX)]
        if not found:
            raise DatasetFormatError(self.root, 0, "holds no pcd*cpos.txt file")
        self.positives = sorted(found)

    def __len__(self) -> int:
        return len(self.positives)

    def __getitem__(self, index: int) -> dict:
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        positives = self.positives[index]
        prefix = positives[: -len(_SUFFIX)]
        rgb = read_image(prefix + "r.png", cv2.IMREAD_COLOR)
        shape = rgb.shape[:2]
        cloud = prefix + ".txt"
        depth = read_cornell_depth(cloud, shape) if os.path.isfile(cloud) else np.full(shape, np.nan, np.float32)
        corners = read_corner_file(positives, nan_corners="skip")
        return item(os.path.basename(prefix), rgb, depth, np.zeros(shape, np.int32), corners)
