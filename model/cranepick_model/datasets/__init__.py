"""Readers of RGB-D grasp datasets, each a sequence of items in the layout ``cranepick_model.data``
expects:

* ``rgb`` (H, W, 3) uint8 BGR
* ``depth`` (H, W) float32 metres, NaN where there is none
* ``instances`` (H, W) int32, 0 the background
* ``grasps`` (N, 5) float32 ``(x, y, w, h, theta_deg)`` in the DESIGN.md §3 convention
* ``corners`` (N, 4, 2) float32, the rectangles as the files store them
* ``name`` str

:class:`OcidGraspDataset` reads the OCID_grasp layout (the real dataset and crane-sim's),
:class:`SileaneDataset` the Siléane bin-picking dataset and :class:`CornellDataset` the Cornell
grasping dataset. A malformed file raises :class:`DatasetFormatError`, whose message names the file
and, where one line is to blame, the line. The C++ readers in ``sim/datasets/`` read the same files
the same way; ``docs/sim.md`` describes the formats.
"""

from ._files import (
    DatasetFormatError,
    DatasetWarning,
    depth_from_millimetres,
    depth_to_millimetres,
    read_corner_file,
)
from .cornell import CornellDataset, read_cornell_depth
from .ocid import OcidGraspDataset
from .sileane import SileaneDataset, read_sileane_camera, read_sileane_objects

__all__ = [
    "CornellDataset",
    "DatasetFormatError",
    "DatasetWarning",
    "OcidGraspDataset",
    "SileaneDataset",
    "depth_from_millimetres",
    "depth_to_millimetres",
    "read_corner_file",
    "read_cornell_depth",
    "read_sileane_camera",
    "read_sileane_objects",
]
