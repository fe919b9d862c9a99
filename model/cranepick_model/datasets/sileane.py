"""The Siléane bin-picking dataset (Brégier et al. 2017): one folder per object with::

    camera_params.txt     "<key> <values>" lines: fu fv cu cv clip_start clip_end (one number each),
                          location (3, the camera position), rotation (4, quaternion w x y z)
    depth/<n>.PNG         16-bit: z = clip_start + (clip_end - clip_start) * v / 65535, 65535 = none
    rgb/<n>.PNG           colour
    segmentation/<n>.PNG  8/16-bit: each pixel the segmentation_id of the object there
    gt/<n>.json           list of objects {"segmentation_id", "R" (3x3), "t" (3), ...}

Instances are numbered 1..N in the order of gt/<n>.json; pixels no listed object claims are
background (0). Siléane has no grasps: ``grasps`` and ``corners`` are empty. Items also carry
``objects``, the parsed gt list. Extensions may be .PNG or .png.
"""

from __future__ import annotations

import json
import math
import os

import cv2
import numpy as np

from ._files import DatasetFormatError, item, parse_number, read_image, read_lines

_COUNTS = {"fu": 1, "fv": 1, "cu": 1, "cv": 1, "clip_start": 1, "clip_end": 1, "location": 3, "rotation": 4}


def read_sileane_camera(path) -> dict:
    """camera_params.txt -> dict of floats (location and rotation as lists). Unknown keys are ignored.

    Raises DatasetFormatError naming file and line for a value that is not a number, a wrong count of
    values or a repeated key; naming the file for a missing key or clip_end <= clip_start.
    """
    values = {}
    for number, line in enumerate(read_lines(path), start=1):
        words = line.split()
        if not words or words[0].startswith("#") or words[0] not in _COUNTS:
            continue
        key, count = words[0], _COUNTS[words[0]]
        if key in values:
            raise DatasetFormatError(path, number, f"{key} is given twice")
        if len(words) != count + 1:
            plural = "" if count == 1 else "s"
            raise DatasetFormatError(path, number, f"{key} needs {count} number{plural}, got {len(words) - 1}")
        numbers = [parse_number(w) for w in words[1:]]
        for word, value in zip(words[1:], numbers):
            if value is None or not math.isfinite(value):
                raise DatasetFormatError(path, number, f"{key}: {word!r} is not a finite number")
        values[key] = numbers[0] if count == 1 else numbers
    for key in _COUNTS:
        if key not in values:
            raise DatasetFormatError(path, 0, f"has no {key}")
    if not values["clip_end"] > values["clip_start"]:
        raise DatasetFormatError(path, 0, "clip_end must be greater than clip_start")
    if not (values["fu"] > 0 and values["fv"] > 0):
        raise DatasetFormatError(path, 0, "fu and fv must be positive")
    return values


def read_sileane_objects(path) -> list[dict]:
    """gt/<n>.json -> list of {"segmentation_id": int, "R": (3, 3) array or None, "t": (3,) array or None}.

    Raises DatasetFormatError naming file and line for JSON that does not parse, and naming the file
    and the object for a missing or malformed field.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetFormatError(path, 0, f"cannot be read ({e})") from e
    try:
        document = json.loads(text)
    except json.JSONDecodeError as e:
        raise DatasetFormatError(path, e.lineno, f"is not valid JSON ({e.msg})") from e
    if not isinstance(document, list):
        raise DatasetFormatError(path, 0, "must hold a list of objects")
    objects = []
    for i, entry in enumerate(document):
        def fail(problem, i=i):
            raise DatasetFormatError(path, 0, f"object {i}: {problem}")

        if not isinstance(entry, dict):
            fail("is not a JSON object")
        sid = entry.get("segmentation_id")
        if isinstance(sid, bool) or not isinstance(sid, int) or not 0 <= sid <= 65535:
            fail("needs an integer segmentation_id in [0, 65535]")
        rotation = translation = None
        if "R" in entry:
            rotation = _numbers(entry["R"], (3, 3))
            if rotation is None:
                fail("R must be a 3x3 list of numbers")
        if "t" in entry:
            translation = _numbers(entry["t"], (3,))
            if translation is None:
                fail("t must be a list of 3 numbers")
        objects.append({"segmentation_id": sid, "R": rotation, "t": translation})
    return objects


def _numbers(value, shape):
    def numeric(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if len(shape) == 2:
        if not isinstance(value, list) or len(value) != shape[0]:
            return None
        rows = [_numbers(row, shape[1:]) for row in value]
        return None if any(r is None for r in rows) else np.stack(rows)
    if not isinstance(value, list) or len(value) != shape[0] or not all(numeric(v) for v in value):
        return None
    return np.asarray(value, np.float64)


def _find_png(folder, name):
    for ext in (".PNG", ".png"):
        path = os.path.join(folder, name + ext)
        if os.path.isfile(path):
            return path
    raise DatasetFormatError(os.path.join(folder, name + ".PNG"), 0, "does not exist (nor with .png)")


class SileaneDataset:
    """Sequence of Siléane items, sorted by name (see the package docstring for the item dict)."""

    def __init__(self, root):
        self.root = os.fspath(root)
        self.camera = read_sileane_camera(os.path.join(self.root, "camera_params.txt"))
        depth_dir = os.path.join(self.root, "depth")
        if not os.path.isdir(depth_dir):
            raise DatasetFormatError(depth_dir, 0, "does not exist")
        self.names = sorted(os.path.splitext(f)[0] for f in os.listdir(depth_dir)
                            if f.lower().endswith(".png") and os.path.isfile(os.path.join(depth_dir, f)))

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: int) -> dict:
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        name = self.names[index]
        depth_file = _find_png(os.path.join(self.root, "depth"), name)
        raw = read_image(depth_file, cv2.IMREAD_UNCHANGED)
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DatasetFormatError(depth_file, 0, "must be a single-channel 16-bit PNG")
        start, end = self.camera["clip_start"], self.camera["clip_end"]
        depth = (start + (end - start) * raw.astype(np.float64) / 65535.0).astype(np.float32)
        depth[raw == 65535] = np.nan
        rgb_file = _find_png(os.path.join(self.root, "rgb"), name)
        rgb = read_image(rgb_file, cv2.IMREAD_COLOR)
        if rgb.shape[:2] != raw.shape:
            raise DatasetFormatError(rgb_file, 0, f"differs in size from {depth_file}")
        mask_file = _find_png(os.path.join(self.root, "segmentation"), name)
        mask = read_image(mask_file, cv2.IMREAD_UNCHANGED)
        if mask.ndim != 2 or mask.dtype not in (np.uint8, np.uint16):
            raise DatasetFormatError(mask_file, 0, "must be a single-channel 8- or 16-bit PNG")
        if mask.shape != raw.shape:
            raise DatasetFormatError(mask_file, 0, f"differs in size from {depth_file}")
        objects = read_sileane_objects(os.path.join(self.root, "gt", name + ".json"))
        lookup = np.zeros(65536, np.int32)
        for i, obj in enumerate(objects):
            lookup[obj["segmentation_id"]] = i + 1
        instances = lookup[mask.astype(np.int64)]
        result = item(name, rgb, depth, instances, np.zeros((0, 4, 2), np.float32))
        result["objects"] = objects
        return result
