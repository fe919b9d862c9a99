"""Test vectors for the C++ detection runtime, computed by the Python reference and PyTorch ops.

    cd model && /usr/bin/python3 ../tests/data/detection/make_vectors.py --out ../tests/data/detection/vectors.json

Sections (all boxes x1, y1, x2, y2 in input pixels, float32 arithmetic as in the reference):
- ``anchors``: cranepick_model.anchors.cell_anchors and grid_anchors for a few levels and grids.
- ``decode``: cranepick_model.box_coder.BoxCoder.decode (with the delta clamp) and clip_boxes.
- ``nms``: torchvision.ops.nms and batched_nms on random, heavily overlapping boxes.
- ``roi_align``: torchvision.ops.roi_align (aligned, sampling ratios 2 and 0) on random features,
  boxes partly outside the map, and cranepick_model.roi_head.roi_levels.
The generator is deterministic (fixed seeds); rerun it when the reference changes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np
import torch
from torchvision.ops import batched_nms, nms, roi_align

sys.path.insert(0, os.getcwd())
from cranepick_model.anchors import cell_anchors, grid_anchors  # noqa: E402
from cranepick_model.box_coder import DELTA_CLAMP, BoxCoder, clip_boxes  # noqa: E402
from cranepick_model.roi_head import roi_levels  # noqa: E402


def flat(t) -> list:
    return [float(f"{v:.9g}") for v in np.asarray(t, np.float32).reshape(-1)]


def random_boxes(rng, n, size, min_wh=2.0, max_wh=30.0):
    xy = rng.uniform(-5, size, (n, 2))
    wh = rng.uniform(min_wh, max_wh, (n, 2))
    return torch.tensor(np.concatenate([xy, xy + wh], axis=1), dtype=torch.float32)


def anchors_section():
    cases = []
    for sizes, ratios, stride, h, w in [([11, 16], [0.5, 0.7, 1.0], 4, 3, 5),
                                         ([45, 64], [0.5, 0.7, 1.0], 16, 2, 3),
                                         ([20], [0.25, 1.0, 2.0], 8, 4, 2)]:
        cases.append({"sizes": sizes, "aspect_ratios": ratios, "stride": stride, "height": h, "width": w,
                      "cell_anchors": flat(cell_anchors(sizes, ratios)),
                      "grid": flat(grid_anchors(sizes, ratios, stride, h, w))})
    return cases


def decode_section(rng):
    reference = random_boxes(rng, 40, 100, 4.0, 60.0)
    deltas = torch.tensor(rng.normal(0, 1.5, (40, 4)), dtype=torch.float32)
    deltas[:4, 2:] = 9.0  # beyond the clamp
    out = []
    for weights in ([1.0, 1.0, 1.0, 1.0], [10.0, 10.0, 5.0, 5.0]):
        boxes = BoxCoder(weights).decode(deltas, reference)
        out.append({"weights": weights, "delta_clamp": DELTA_CLAMP, "reference": flat(reference),
                    "deltas": flat(deltas), "decoded": flat(boxes),
                    "clipped_h": 72, "clipped_w": 96, "clipped": flat(clip_boxes(boxes, 72, 96))})
    return out


def nms_section(rng):
    out = []
    for n, iou in [(60, 0.7), (80, 0.3), (40, 0.5)]:
        boxes = random_boxes(rng, n, 40)
        scores = torch.tensor(rng.random(n), dtype=torch.float32)
        labels = torch.tensor(rng.integers(1, 4, n), dtype=torch.int64)
        out.append({"iou": iou, "boxes": flat(boxes), "scores": flat(scores), "labels": labels.tolist(),
                    "keep": nms(boxes, scores, iou).tolist(),
                    "batched_keep": batched_nms(boxes, scores, labels, iou).tolist()})
    return out


def roi_align_section(rng):
    out = []
    for c, h, w, stride, ratio in [(3, 10, 12, 4, 2), (2, 7, 9, 8, 0), (4, 5, 6, 16, 2)]:
        feats = torch.tensor(rng.normal(0, 1, (1, c, h, w)), dtype=torch.float32)
        boxes = random_boxes(rng, 12, w * stride, 1.0, 14.0 * stride / 4)
        boxes[0] = torch.tensor([-10.0, -10.0, 3.0, 2.0])  # mostly outside
        boxes[1] = torch.tensor([w * stride - 4.0, h * stride - 4.0, w * stride + 8.0, h * stride + 6.0])
        rois = torch.cat([torch.zeros((len(boxes), 1)), boxes], dim=1)
        pooled = roi_align(feats, rois, (7, 7), spatial_scale=1.0 / stride, sampling_ratio=ratio, aligned=True)
        out.append({"channels": c, "height": h, "width": w, "stride": stride, "sampling_ratio": ratio,
                    "output_size": 7, "features": flat(feats), "boxes": flat(boxes), "pooled": flat(pooled)})
    return out


def roi_level_section(rng):
    boxes = random_boxes(rng, 100, 384, 1.0, 300.0)
    boxes[0] = torch.tensor([10.0, 10.0, 10.0, 10.0])  # zero area
    boxes[1] = torch.tensor([0.0, 0.0, 56.0, 56.0])  # exactly on a level boundary (224 / 4)
    boxes[2] = torch.tensor([0.0, 0.0, 112.0, 112.0])
    return {"levels": [2, 3, 4, 5], "canonical_scale": 224, "canonical_level": 4, "boxes": flat(boxes),
            "level": roi_levels(boxes, [2, 3, 4, 5], 224, 4).tolist()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(20240611)
    vectors = {"description": __doc__.strip().split("\n")[0], "anchors": anchors_section(),
               "decode": decode_section(rng), "nms": nms_section(rng), "roi_align": roi_align_section(rng),
               "roi_levels": roi_level_section(rng)}
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(vectors, f, separators=(",", ":"))
        f.write("\n")
    print(f"make_vectors: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
