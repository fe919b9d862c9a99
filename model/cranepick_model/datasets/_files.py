"""What the readers share: the error type, images and text read with errors naming the file, depth
in millimetres, and grasp corner files (four ``x y`` lines per rectangle)."""

from __future__ import annotations

import math
import os
import warnings

import cv2
import numpy as np

from .. import geometry


class DatasetFormatError(Exception):
    """A dataset file that is missing, unreadable or malformed.

    ``str(error)`` reads ``<file>:<line>: <problem>``, or ``<file>: <problem>`` when no single line
    is to blame (``line`` is then 0).
    """

    def __init__(self, file, line: int, problem: str):
        self.file = os.fspath(file)
        self.line = int(line)
        self.problem = problem
        where = f"{self.file}:{self.line}" if self.line > 0 else self.file
        super().__init__(f"{where}: {problem}")


class DatasetWarning(UserWarning):
    """Something a reader skipped (e.g. a Cornell rectangle with NaN corners); names file:line."""


def read_image(path, flags: int) -> np.ndarray:
    """``cv2.imread(path, flags)``; raises DatasetFormatError when missing or undecodable."""
    if not os.path.isfile(path):
        raise DatasetFormatError(path, 0, "does not exist")
    image = cv2.imread(os.fspath(path), flags)
    if image is None:
        raise DatasetFormatError(path, 0, "is not an image OpenCV can read")
    return image


def read_lines(path) -> list[str]:
    """The lines of a text file without line endings; raises DatasetFormatError when unreadable."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetFormatError(path, 0, f"cannot be read ({e})") from e


def parse_number(word: str):
    """A float (NaN included), or None when ``word`` is not a number."""
    try:
        return float(word)
    except ValueError:
        return None


def depth_from_millimetres(millimetres: np.ndarray) -> np.ndarray:
    """uint16 millimetres with 0 for none (OCID) -> float32 metres with NaN."""
    depth = millimetres.astype(np.float32) / np.float32(1000.0)  # correctly rounded: 1500 -> 1.5
    depth[millimetres == 0] = np.nan
    return depth


def depth_to_millimetres(depth: np.ndarray) -> np.ndarray:
    """float32 metres (NaN, or outside 1..65535 mm: none) -> uint16 millimetres, rounded."""
    mm = np.round(np.asarray(depth, np.float64) * 1000.0)
    valid = np.isfinite(mm) & (mm >= 1.0) & (mm <= 65535.0)
    out = np.zeros(mm.shape, np.uint16)
    out[valid] = mm[valid].astype(np.uint16)
    return out


def read_corner_file(path, nan_corners: str = "error") -> np.ndarray:
    """Corners (N, 4, 2) float32 of a grasp file: four lines ``x y`` per rectangle, blank lines
    ignored, corner 0 -> 1 along the closing direction (DESIGN.md §3).

    Raises DatasetFormatError naming file and line for a line that is not two numbers, a rectangle
    left incomplete at the end, a zero-size rectangle, or (``nan_corners="error"``) a NaN corner;
    with ``nan_corners="skip"`` such rectangles are left out with a :class:`DatasetWarning`.
    """
    if nan_corners not in ("error", "skip"):
        raise ValueError(f"nan_corners must be 'error' or 'skip', not {nan_corners!r}")
    rectangles = []
    corners = []
    first_line = nan_line = 0
    for number, line in enumerate(read_lines(path), start=1):
        words = line.split()
        if not words:
            continue
        values = [parse_number(w) for w in words] if len(words) == 2 else [None]
        if any(v is None for v in values):
            raise DatasetFormatError(path, number, f"expected a corner 'x y' (two numbers), got {line!r}")
        if not corners:
            first_line, nan_line = number, 0
        if nan_line == 0 and any(math.isnan(v) for v in values):
            nan_line = number
        corners.append(values)
        if len(corners) < 4:
            continue
        quad, corners = np.asarray(corners, np.float64), []
        if nan_line:
            if nan_corners == "error":
                raise DatasetFormatError(path, nan_line, "corner is not a number (NaN)")
            warnings.warn(f"{os.fspath(path)}:{nan_line}: rectangle with a NaN corner skipped", DatasetWarning,
                          stacklevel=2)
            continue
        if not np.isfinite(quad).all():
            raise DatasetFormatError(path, first_line, "bad rectangle: a corner is not a finite number")
        if np.linalg.norm(quad[1] - quad[0]) == 0.0:
            raise DatasetFormatError(path, first_line, "bad rectangle: the opening width (corner 1 to corner 2) is zero")
        if np.linalg.norm(quad[2] - quad[1]) == 0.0:
            raise DatasetFormatError(path, first_line, "bad rectangle: the jaw width (corner 2 to corner 3) is zero")
        rectangles.append(quad)
    if corners:
        raise DatasetFormatError(path, first_line,
                                 f"rectangle starting here has only {len(corners)} of 4 corners at the end of the file")
    if not rectangles:
        return np.zeros((0, 4, 2), np.float32)
    return np.asarray(rectangles, np.float32)


def grasps_from_corners(corners: np.ndarray) -> np.ndarray:
    """(N, 4, 2) corners -> (N, 5) float32 grasps ``(x, y, w, h, theta_deg)``."""
    if len(corners) == 0:
        return np.zeros((0, 5), np.float32)
    grasps = geometry.grasps_from_corners(corners).astype(np.float32)
    grasps[:, 4] = np.where(grasps[:, 4] >= 180.0, 0.0, grasps[:, 4])  # float32 rounding of 179.99…
    return grasps


def item(name: str, rgb, depth, instances, corners) -> dict:
    """The item dict every reader returns."""
    return {
        "rgb": rgb,
        "depth": depth.astype(np.float32, copy=False),
        "instances": instances.astype(np.int32, copy=False),
        "grasps": grasps_from_corners(corners),
        "corners": corners.astype(np.float32, copy=False),
        "name": name,
    }
