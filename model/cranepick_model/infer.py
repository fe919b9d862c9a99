"""Reference inference on the exported graphs through OpenCV DNN, writing detections as JSON.

    cd model && /usr/bin/python3 -m cranepick_model.infer --weights weights/default \
        --rgb frame.png --depth depth.png [--depth-scale 0.001] --out detections.json [--masks DIR]

Depth is a 16-bit PNG in millimetres with 0 invalid (the OCID convention; ``--depth-scale`` metres
per unit) or a .npy/.exr float image in metres with NaN invalid. The JSON holds the image size, the
model name and per grasp, sorted by score: ``x, y, w, h, theta_deg, score`` in camera pixels and,
for the first ``max_masks_per_image``, ``mask_area`` and ``mask_centroid``; ``foreground_fraction``
for the image. This output is the parity target of the C++ runtime.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import cv2
import numpy as np

from . import runtime


def read_depth(path: str, scale: float) -> np.ndarray:
    if path.endswith(".npy"):
        depth = np.load(path).astype(np.float32)
    else:
        raw = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"{path}: cannot read depth image")
        if raw.ndim != 2:
            raise ValueError(f"{path}: depth image must have one channel, got {raw.shape}")
        if raw.dtype == np.uint16:
            depth = raw.astype(np.float32) * scale
            depth[raw == 0] = np.nan
        else:
            depth = raw.astype(np.float32)
    if depth.ndim != 2:
        raise ValueError(f"{path}: depth must be a 2-D array, got shape {depth.shape}")
    return depth


def detections_to_json(out: dict, image_shape, model_name: str) -> dict:
    h0, w0 = image_shape[:2]
    grasps = []
    for i, (g, s) in enumerate(zip(out["grasps"], out["scores"])):
        entry = {"x": float(g[0]), "y": float(g[1]), "w": float(g[2]), "h": float(g[3]),
                 "theta_deg": float(g[4]), "score": float(s)}
        if i < len(out["masks"]):
            rows, cols = np.nonzero(out["masks"][i])
            entry["mask_area"] = int(len(rows))
            entry["mask_centroid"] = [float(cols.mean()), float(rows.mean())] if len(rows) else None
        grasps.append(entry)
    return {"model": model_name, "width": int(w0), "height": int(h0),
            "foreground_fraction": float(out["foreground"].mean()), "grasps": grasps}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.infer", description=__doc__.split("\n")[0])
    parser.add_argument("--weights", required=True, help="exported weights folder (manifest.json + graphs)")
    parser.add_argument("--rgb", required=True, help="colour image (read as BGR)")
    parser.add_argument("--depth", required=True, help="depth: 16-bit PNG (mm, 0 invalid) or .npy metres")
    parser.add_argument("--depth-scale", type=float, default=0.001, help="metres per depth PNG unit (default 0.001)")
    parser.add_argument("--out", required=True, help="JSON file to write")
    parser.add_argument("--masks", help="folder to write the instance masks as PNGs (mask_<i>.png)")
    args = parser.parse_args(argv)
    cv2.setNumThreads(2)
    try:
        manifest = runtime.load_manifest(args.weights)
        pipeline = runtime.Pipeline(manifest, runtime.OpenCVEngine(args.weights, manifest))
        bgr = cv2.imread(args.rgb, cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"{args.rgb}: cannot read colour image")
        depth = read_depth(args.depth, args.depth_scale)
        if depth.shape != bgr.shape[:2]:
            raise ValueError(f"{args.depth}: depth size {depth.shape[::-1]} differs from colour size {bgr.shape[1::-1]}")
    except (FileNotFoundError, ValueError) as e:
        print(f"infer: {e}", file=sys.stderr)
        return 2
    out = pipeline(bgr, depth)
    result = detections_to_json(out, bgr.shape, manifest["name"])
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=1)
    if args.masks:
        os.makedirs(args.masks, exist_ok=True)
        for i, m in enumerate(out["masks"]):
            cv2.imwrite(os.path.join(args.masks, f"mask_{i}.png"), m.astype(np.uint8) * 255)
    print(f"infer: grasps={len(result['grasps'])} masks={len(out['masks'])} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
