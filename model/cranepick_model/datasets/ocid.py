"""The OCID_grasp layout (Ainetter & Fraundorfer 2021), shared by the real dataset and crane-sim's::

    ROOT/data_split/<split>.txt    one line per image: "<sequence dir>,<image file>"
    ROOT/<seq>/rgb/<image>                        colour PNG
    ROOT/<seq>/depth/<image>                      16-bit PNG, millimetres, 0 = none
    ROOT/<seq>/seg_mask_instances_combi/<image>   8/16-bit PNG, 0 = background
    ROOT/<seq>/Annotations/<image stem>.txt       four "x y" lines per rectangle

The real dataset's sequences are class folders (``ARID20/table/top/seq08``) and its masks are in
``seg_mask_labeled_combi`` (read as they are when there is no instance mask); crane-sim writes one
sequence, ``.``, and adds ``scenes/*.json`` and ``camera.yaml``.
"""

from __future__ import annotations

import os

import cv2

from ._files import DatasetFormatError, depth_from_millimetres, item, read_corner_file, read_image, read_lines

INSTANCE_DIR = "seg_mask_instances_combi"
LABEL_DIR = "seg_mask_labeled_combi"


class OcidGraspDataset:
    """Sequence of OCID_grasp-layout items (see the package docstring for the item dict).

    Reading the split checks every line (``<dir>,<file>``) and that each listed colour image exists;
    items are read when indexed. Errors are :class:`DatasetFormatError` naming file and line.
    """

    def __init__(self, root, split: str = "training_0"):
        self.root = os.fspath(root)
        self.split_file = os.path.join(self.root, "data_split", f"{split}.txt")
        if not os.path.isfile(self.split_file):
            raise DatasetFormatError(self.split_file, 0, f"does not exist (no split {split!r})")
        self.entries = []
        for number, line in enumerate(read_lines(self.split_file), start=1):
            if not line.strip():
                continue
            parts = line.split(",")
            if len(parts) != 2 or not parts[1]:
                raise DatasetFormatError(self.split_file, number, f"expected '<sequence dir>,<image file>', got {line!r}")
            sequence, image = parts
            rgb = os.path.join(self.root, sequence, "rgb", image)
            if not os.path.isfile(rgb):
                raise DatasetFormatError(self.split_file, number, f"lists {rgb}, which does not exist")
            self.entries.append((sequence, image))

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, index: int) -> dict:
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        sequence, image = self.entries[index]
        folder = os.path.join(self.root, sequence)
        stem = os.path.splitext(image)[0]
        rgb_file = os.path.join(folder, "rgb", image)
        rgb = read_image(rgb_file, cv2.IMREAD_COLOR)
        depth_file = os.path.join(folder, "depth", image)
        millimetres = read_image(depth_file, cv2.IMREAD_UNCHANGED)
        if millimetres.dtype != "uint16" or millimetres.ndim != 2:
            raise DatasetFormatError(depth_file, 0, "must be a single-channel 16-bit PNG (millimetres)")
        _same_size(rgb, rgb_file, millimetres, depth_file)
        mask_file = os.path.join(folder, INSTANCE_DIR, image)
        if not os.path.exists(mask_file):
            labels = os.path.join(folder, LABEL_DIR, image)
            if not os.path.exists(labels):
                raise DatasetFormatError(mask_file, 0, f"does not exist (nor does {labels})")
            mask_file = labels
        mask = read_image(mask_file, cv2.IMREAD_UNCHANGED)
        if mask.ndim != 2 or mask.dtype not in ("uint8", "uint16"):
            raise DatasetFormatError(mask_file, 0, "must be a single-channel 8- or 16-bit PNG")
        _same_size(rgb, rgb_file, mask, mask_file)
        annotation_file = os.path.join(folder, "Annotations", stem + ".txt")
        if not os.path.isfile(annotation_file):
            raise DatasetFormatError(annotation_file, 0, "does not exist")
        corners = read_corner_file(annotation_file, nan_corners="error")
        name = os.path.normpath(os.path.join(sequence, stem))
        return item(name, rgb, depth_from_millimetres(millimetres), mask, corners)


def _same_size(reference, reference_file, other, other_file):
    if reference.shape[:2] != other.shape[:2]:
        (h, w), (rh, rw) = other.shape[:2], reference.shape[:2]
        raise DatasetFormatError(other_file, 0, f"is {w}x{h} but {reference_file} is {rw}x{rh}")
