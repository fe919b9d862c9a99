"""Evaluation of a model on a dataset with the metrics of :mod:`metrics`.

    cd model && /usr/bin/python3 -m cranepick_model.evaluate --weights weights/default --data DIR \
        [--split validation_0] [--engine opencv|torch] [--limit N] [--json OUT] [--breakdown] [--refiner PT | --no-refiner]

``--weights`` is an exported weights folder (manifest.json + graphs, run through OpenCV DNN, the
runtime's own path) or, with ``--engine torch``, a folder or file holding model.pt / checkpoint.pt.
The last line printed is ``eval: images=N grasp_acc=A inst_iou=I fgbg_iou=F``. ``--breakdown``
prints before it where the instance IoU goes (:mod:`mask_errors`: boundary band, another log,
background, missing interior; by touching or not and by width; the cap of the mask grid), where the
fg/bg IoU goes and why top grasps fail (:mod:`grasp_errors`). A folder
whose manifest has a ``refiner`` section is evaluated with it (as graspd runs it); ``--no-refiner``
scores its coarse masks, ``--refiner PT`` a trained refiner.pt instead; a ``rerank`` section orders the
grasps (rerank.py), ``--no-rerank`` keeps the grasp head's order.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import torch

from . import grasp_errors, mask_errors, metrics, refine, runtime
from .checkpoint import load_network
from .datasets import DatasetFormatError
from .manifest import build_manifest
from .progress import Progress
from .train import open_dataset


def pipeline_for(weights: str, engine: str):
    if engine == "opencv":
        manifest = runtime.load_manifest(weights)
        return runtime.Pipeline(manifest, runtime.OpenCVEngine(weights, manifest))
    path = weights
    if os.path.isdir(weights):
        for name in ("model.pt", "checkpoint.pt"):
            if os.path.isfile(os.path.join(weights, name)):
                path = os.path.join(weights, name)
                break
        else:
            raise FileNotFoundError(f"{weights}: no model.pt or checkpoint.pt in this folder")
    net, _ = load_network(path)
    return runtime.Pipeline(build_manifest(net.cfg), runtime.TorchEngine(net))


def mask_grid(manifest: dict) -> tuple[int, int]:
    """The instance head's logit grid (width, height): the network input over the segmentation stride."""
    stride = manifest["segmentation"]["stride"]
    return manifest["input"]["width"] // stride, manifest["input"]["height"] // stride


def evaluate_items(pipeline, items, progress: bool = False, breakdown: bool = False) -> dict:
    """Runs the pipeline on dataset items (dicts, see data.py) and returns the metrics summary; with
    breakdown, its "mask_errors" too (mask_errors.MaskErrorBreakdown.summary)."""
    grid = mask_grid(pipeline.m)
    ev = metrics.Evaluation(mask_errors.MaskErrorBreakdown(grid) if breakdown else None,
                            mask_errors.ForegroundErrors(grid) if breakdown else None,
                            grasp_errors.GraspErrors() if breakdown else None)
    bar = Progress(len(items), label="evaluate", unit="img") if progress else None
    t0 = time.time()
    for item in items:
        out = pipeline(item["rgb"], item["depth"])
        masks = out["masks"]
        if len(masks) < len(out["grasps"]):
            pad = np.zeros((len(out["grasps"]) - len(masks),) + masks.shape[1:], bool)
            masks = np.concatenate([masks, pad])
        ev.add(pred_grasps=out["grasps"], pred_scores=out["scores"], pred_masks=masks,
               pred_foreground=out["foreground"], gt_grasps=item["grasps"], gt_instances=item["instances"])
        if bar:
            bar.update()
    if bar:
        bar.close()
    summary = ev.summary()
    summary["seconds_per_image"] = (time.time() - t0) / max(len(items) if hasattr(items, "__len__") else 1, 1)
    return summary


class _Limited:
    def __init__(self, seq, limit):
        self.seq, self.n = seq, min(len(seq), limit) if limit else len(seq)

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        if i >= self.n:
            raise IndexError(i)
        return self.seq[i]


def evaluate_weights(weights: str, data_root: str, split: str = "validation_0", engine: str = "opencv",
                     limit: int | None = None, progress: bool = False, breakdown: bool = False,
                     refiner: str | None = None, no_refiner: bool = False, no_rerank: bool = False) -> dict:
    dataset = open_dataset(data_root, split)
    pipeline = pipeline_for(weights, engine)
    if no_rerank:
        pipeline.rerank = None
    if refiner:
        pipeline.refiner = refine.TorchRefiner(refine.load(refiner))
    elif no_refiner:
        pipeline.refiner = None
    return evaluate_items(pipeline, _Limited(dataset, limit), progress, breakdown)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.evaluate", description=__doc__.split("\n")[0])
    parser.add_argument("--weights", required=True, help="weights folder (or model.pt with --engine torch)")
    parser.add_argument("--data", required=True, help="dataset folder (OCID_grasp layout)")
    parser.add_argument("--split", default="validation_0", help="split name (default: validation_0)")
    parser.add_argument("--engine", choices=("opencv", "torch"), default="opencv")
    parser.add_argument("--limit", type=int, help="evaluate only the first N images")
    parser.add_argument("--json", help="also write the summary as JSON to this file")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--breakdown", action="store_true",
                        help="where the instance and fg/bg IoU (mask_errors) and the grasp accuracy (grasp_errors) go")
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--refiner", help="refine each mask at camera resolution with this refiner.pt (refine.py)")
    choice.add_argument("--no-refiner", action="store_true",
                        help="the coarse masks, even where the weights folder ships a refiner")
    parser.add_argument("--no-rerank", action="store_true",
                        help="the grasp head's order, even where the weights folder ships a re-ranking (rerank.py)")
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    import cv2

    cv2.setNumThreads(2)
    if args.limit is not None and args.limit < 1:
        print("evaluate: --limit must be at least 1", file=sys.stderr)
        return 2
    if not os.path.exists(args.weights):
        print(f"evaluate: --weights {args.weights}: no such file or folder", file=sys.stderr)
        return 2
    if not os.path.isdir(args.data):
        print(f"evaluate: --data {args.data}: no such folder", file=sys.stderr)
        return 2
    try:
        summary = evaluate_weights(args.weights, args.data, args.split, args.engine, args.limit,
                                   not args.no_progress, args.breakdown, args.refiner, args.no_refiner,
                                   args.no_rerank)
    except (FileNotFoundError, ValueError, DatasetFormatError) as e:
        print(f"evaluate: {e}", file=sys.stderr)
        return 2
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(summary, f, indent=1)
    if "mask_errors" in summary:
        print(mask_errors.format_table(summary["mask_errors"]))
    if "foreground_errors" in summary:
        print(mask_errors.format_foreground(summary["foreground_errors"]))
    if "grasp_errors" in summary:
        print(grasp_errors.format_line(summary["grasp_errors"]))
    print("evaluate: " + " ".join(f"{k}={v:.4f}" if isinstance(v, float) else f"{k}={v}"
                                  for k, v in summary.items() if not isinstance(v, dict)))
    print(metrics.format_line(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
