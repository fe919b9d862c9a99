"""Fitting the grasp re-ranking (:mod:`rerank`) on a dataset split through the exported model.

    cd model && /usr/bin/python3 -m cranepick_model.rerank_train fit --weights W --data D [--split training_0] \
        [--scenes 300] [--into W]

Runs the weights folder's model (OpenCV DNN, its re-ranking left out) over the first ``--scenes`` scenes,
labels each candidate by whether it passes the Jaccard criterion for the log under it, fits
:func:`rerank.fit_weights` and, with ``--into``, writes the manifest's ``rerank`` section.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from . import rerank, runtime
from .progress import Progress
from .train import open_dataset


def fit(weights: str, data_root: str, split: str, scenes: int, into: str | None, progress: bool) -> int:
    manifest = runtime.load_manifest(weights)
    manifest.pop("rerank", None)  # the network's own order and scores are what it learns from
    pipeline = runtime.Pipeline(manifest, runtime.OpenCVEngine(weights, manifest))
    pipeline.refiner = None
    dataset = open_dataset(data_root, split)
    n = min(len(dataset), scenes)
    cfg = dict(rerank.DEFAULTS)
    xs, ys = [], []
    bar = Progress(n, label="rerank", unit="scene") if progress else None
    t0 = time.time()
    for i in range(n):
        item = dataset[i]
        out = pipeline(item["rgb"], item["depth"], with_masks=False)
        xs.append(rerank.features(out["grasps"], out["scores"], item["depth"], cfg))
        ys.append(rerank.labels(out["grasps"], item["grasps"], item["instances"]))
        if bar:
            bar.update()
    if bar:
        bar.close()
    x, y = np.concatenate(xs), np.concatenate(ys)
    if len(y) == 0 or y.min() == y.max():
        raise ValueError(f"{data_root} {split}: {len(y)} candidates over {n} scenes, all of one kind: nothing to fit")
    w, b = rerank.fit_weights(x, y)
    training = {"split": split, "scenes": n, "candidates": int(len(y)), "correct_fraction": float(y.mean()),
                "command": f"rerank_train fit --weights W --data D --split {split} --scenes {scenes}",
                "seconds": round(time.time() - t0, 1)}
    section = rerank.section_of(cfg, w, b, training)
    print("rerank_train: weights " + " ".join(f"{v:.3f}" for v in w) + f" bias {b:.3f} over {len(y)} candidates of {n} scenes",
          flush=True)
    if into:
        rerank.write_into(into, section)
        print(f"rerank_train: wrote the manifest's rerank section into {into}", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.rerank_train", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="fit the re-ranking on a dataset split through the exported model")
    f.add_argument("--weights", required=True, help="the weights folder whose candidates it re-ranks")
    f.add_argument("--data", required=True)
    f.add_argument("--split", default="training_0")
    f.add_argument("--scenes", type=int, default=300)
    f.add_argument("--into", help="write the manifest's rerank section into this weights folder")
    f.add_argument("--threads", type=int, default=2)
    f.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    import cv2
    import torch

    cv2.setNumThreads(args.threads)
    torch.set_num_threads(args.threads)
    if args.scenes < 1:
        print("rerank_train: --scenes must be at least 1", file=sys.stderr)
        return 2
    try:
        return fit(args.weights, args.data, args.split, args.scenes, args.into, not args.no_progress)
    except (FileNotFoundError, ValueError) as e:
        print(f"rerank_train: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
