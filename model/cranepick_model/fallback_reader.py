"""A minimal reader of the crane-sim OCID_grasp layout, used only while ``cranepick_model.datasets``
(issue 4, owned by the dataset engineer) is not available in the checkout.

It yields the agreed item layout (see data.py) for ``<root>/data_split/<split>.txt`` lines
``<folder>,<file>.png`` with ``rgb/``, ``depth/`` (uint16 mm, 0 invalid), ``seg_mask_instances_combi/``
and ``Annotations/<file>.txt`` (four ``x y`` corner lines per rectangle, first edge along the closing
direction) under ``<root>/<folder>``. Errors name the file.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from . import geometry


class FallbackFormatError(ValueError):
    pass


class SimpleOcidDataset:
    def __init__(self, root: str, split: str = "training_0"):
        self.root = root
        path = os.path.join(root, "data_split", f"{split}.txt")
        if not os.path.isfile(path):
            raise FallbackFormatError(f"{path}: split file not found")
        self.entries = []
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                line = line.strip()
                if not line:
                    continue
                if "," not in line:
                    raise FallbackFormatError(f"{path}:{n}: expected '<folder>,<file>', got {line!r}")
                folder, name = line.split(",", 1)
                self.entries.append((os.path.join(root, folder), name))

    def __len__(self):
        return len(self.entries)

    def __getitem__(self, i):
        folder, name = self.entries[i]
        stem = os.path.splitext(name)[0]

        def read(sub, flags):
            p = os.path.join(folder, sub, name)
            img = cv2.imread(p, flags)
            if img is None:
                raise FallbackFormatError(f"{p}: cannot read image")
            return img

        rgb = read("rgb", cv2.IMREAD_COLOR)
        raw = read("depth", cv2.IMREAD_UNCHANGED)
        depth = raw.astype(np.float32) / 1000.0
        depth[raw == 0] = np.nan
        instances = read("seg_mask_instances_combi", cv2.IMREAD_UNCHANGED).astype(np.int32)
        ann = os.path.join(folder, "Annotations", stem + ".txt")
        try:
            values = np.loadtxt(ann, dtype=np.float64, ndmin=2) if os.path.getsize(ann) else np.zeros((0, 2))
        except (OSError, ValueError) as e:
            raise FallbackFormatError(f"{ann}: {e}") from None
        if values.shape[1] != 2 or len(values) % 4:
            raise FallbackFormatError(f"{ann}: expected groups of four 'x y' lines, got {values.shape}")
        corners = values.reshape(-1, 4, 2)
        grasps = geometry.grasps_from_corners(corners).astype(np.float32)
        return {"rgb": rgb, "depth": depth, "instances": instances, "grasps": grasps,
                "corners": corners.astype(np.float32), "name": stem}
