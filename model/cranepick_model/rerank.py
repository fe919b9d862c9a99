"""Grasp order by the room beside the jaws: a linear re-ranking of the grasp head's candidates.

Why (docs/benchmarks.md, "Why the top grasps fail"): nearly every top grasp that fails the Jaccard
criterion has the right angle at a place the labels refuse, mostly where a neighbouring log blocks
the open grapple, and in more than half of those a correct grasp of the same log was ranked below
it. The grasp head scores its RoI features; it does not measure the clearance beside the log. So
each candidate (camera pixels ``x, y, w, h, theta_deg``; camera depth in metres) gets
:func:`features`:

* the network's score;
* for each jaw offset k of :data:`JAW_OFFSETS`, for each side of the grasp (along its closing
  direction, ``w / 2 + k w`` from the centre), the smallest depth of three points across the plate
  (``-h / 2, 0, h / 2`` along the log) minus the depth at the centre: positive where the jaw's place
  lies below the log's top (free), about zero or negative where another log is there. Per k the
  smaller and the larger of the two sides, each clipped to ``±clip_m`` and divided by it;
* whether the centre has no depth.

Depths are medians of the valid pixels of the ``(2 half + 1)^2`` window about the rounded point
(:func:`refine.centre_depth`); a side with no valid depth, or a centre without, reads 0. The
new score is ``weights . features + bias``, fitted by logistic regression on whether each candidate
passes the Jaccard criterion for the log under it (``rerank_train fit``), on the training split's scenes through
the exported model. The manifest's ``rerank`` section carries the settings and the weights; the
runtimes (runtime.Pipeline, detection::Pipeline) sort the candidates by it and report it as the
score. graspd runs it only with ``model.rerank_grasps: true``.

    cd model && /usr/bin/python3 -m cranepick_model.rerank_train fit --weights W --data D [--scenes 300] --into W

(:mod:`rerank_train` runs the exported model over the scenes; this module is what the runtime needs.)
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from . import metrics, refine

JAW_OFFSETS = (0.1, 0.2, 0.35, 0.5)
ALONG = (-0.5, 0.0, 0.5)  # of h
DEFAULTS = {"jaw_offsets": list(JAW_OFFSETS), "along": list(ALONG), "window_half_px": 2, "clip_m": 0.1}


def feature_count(cfg: dict) -> int:
    return 1 + 2 * len(cfg["jaw_offsets"]) + 1


def features(grasps: np.ndarray, scores: np.ndarray, depth_m: np.ndarray, cfg: dict) -> np.ndarray:
    """(K, F) float32 of camera grasps (K, 5) with their network scores (K,) on the camera depth."""
    grasps = np.asarray(grasps, np.float64).reshape(-1, 5)
    out = np.zeros((len(grasps), feature_count(cfg)), np.float32)
    half, clip = int(cfg["window_half_px"]), float(cfg["clip_m"])
    for i, (x, y, w, h, theta) in enumerate(grasps):
        f = [float(scores[i])]
        zc = refine.centre_depth(depth_m, x, y, half)
        c, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
        for k in cfg["jaw_offsets"]:
            d = w / 2 + k * w
            sides = []
            for sign in (-1.0, 1.0):
                zs = [refine.centre_depth(depth_m, x + sign * d * c - a * h * s, y - sign * d * s - a * h * c, half)
                      for a in cfg["along"]]
                zs = [z for z in zs if math.isfinite(z)]
                sides.append(min(zs) - zc if zs and math.isfinite(zc) else 0.0)
            f += [min(max(min(sides), -clip), clip) / clip, min(max(max(sides), -clip), clip) / clip]
        f.append(0.0 if math.isfinite(zc) else 1.0)
        out[i] = f
    return out


def scores_of(section: dict, grasps: np.ndarray, scores: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """The re-ranked scores (K,) float32 of a manifest's ``rerank`` section."""
    x = features(grasps, scores, depth_m, section["features"])
    w = np.asarray(section["weights"], np.float64)
    return (x.astype(np.float64) @ w + float(section["bias"])).astype(np.float32)


def section_of(cfg: dict, weights: np.ndarray, bias: float, training: dict) -> dict:
    return {"features": dict(cfg), "weights": [float(v) for v in weights], "bias": float(bias),
            "definition": ("cranepick_model/rerank.py: score = weights . features + bias over each camera grasp's "
                           "features in this order: the network's score; per jaw offset k, of the two sides' "
                           "(min over along a of the window depth at (x + sign (w/2 + k w) cos t - a h sin t, "
                           "y - sign (w/2 + k w) sin t - a h cos t)) minus the window depth at the centre "
                           "(0 where either has no valid depth), the smaller then the larger, each clipped to "
                           "+-clip_m and divided by it; 1 where the centre has no depth, else 0; window depth = "
                           "median of the valid depths of the (2 window_half_px + 1)^2 pixels about the rounded "
                           "point; candidates sorted by it (stable), and it is their score"),
            "training": training}


def fit_weights(x: np.ndarray, y: np.ndarray, l2: float = 1e-3) -> tuple[np.ndarray, float]:
    """Logistic regression (LBFGS, L2 on the weights, not the bias)."""
    import torch

    xt, yt = torch.from_numpy(x.astype(np.float32)), torch.from_numpy(y.astype(np.float32))
    w = torch.zeros(x.shape[1] + 1, dtype=torch.float32, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=500, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(xt @ w[:-1] + w[-1], yt) + l2 * (w[:-1] ** 2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    out = w.detach().numpy().astype(np.float64)
    return out[:-1], float(out[-1])


def labels(pred_grasps: np.ndarray, gt_grasps: np.ndarray, instances: np.ndarray) -> np.ndarray:
    """1 where a candidate passes the Jaccard criterion for the log under its centre, else 0."""
    gt = np.asarray(gt_grasps, np.float64).reshape(-1, 5)
    pred = np.asarray(pred_grasps, np.float64).reshape(-1, 5)
    gt_ids = metrics._ids_under(gt, instances)
    pred_ids = metrics._ids_under(pred, instances)
    return np.array([float(pid > 0 and metrics.grasp_is_correct(g, gt[gt_ids == pid])) for g, pid in zip(pred, pred_ids)],
                    np.float32)


def write_into(weights_dir: str, section: dict) -> None:
    """``section`` as the manifest's ``rerank``, the file written whole before it replaces the old one."""
    path = os.path.join(weights_dir, "manifest.json")
    with open(path, encoding="utf-8") as f:
        manifest = json.load(f)
    manifest["rerank"] = section
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)
