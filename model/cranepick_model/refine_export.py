"""The refiner (:mod:`refine`) as ONNX graphs OpenCV DNN runs, parity-checked.

Two graphs, the split the C++ runtime will run (docs/model.md, "Mask refinement"):

* ``refine_features.onnx``: ``image`` (1, 3, H, W) normalised as the trunk's input, ``depth``
  (1, 2, H, W) from :func:`refine.depth_channels` of the input-resolution depth, ``seg_features``
  (1, Cs, H/4, W/4) the trunk's -> ``fine`` (1, Cf, H/2, W/2), ``context`` (1, Cc, H/4, W/4); once a frame;
* ``refine_points.onnx``: ``point_features`` (1, K, N, 1), N any -> ``logit_delta`` (1, 1, N, 1); once a
  mask, over its band's points, whose K = :func:`refine.point_channels` features the runtime gathers
  itself (bilinear samples of ``fine`` and ``context``, the raw pixel features) in
  :func:`refine.point_features`' order.

Not yet part of a shipped weights folder: the C++ manifest parser refuses graphs it does not run.
Until it is, ``python3 -m cranepick_model.refine_export --refiner R/refiner.pt [--cache R/cache]``
exports, checks parity and prints what the graphs cost in OpenCV DNN (and, with a cache, how many
band points the runtime's masks have), the figures docs/benchmarks.md quotes.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np
import torch

from . import refine
from .export import _export


def export_refiner(refiner: refine.Refiner, input_hw=(288, 384)) -> dict[str, bytes]:
    refiner = refiner.eval()
    h, w = input_hw
    cfg = refiner.cfg
    g = torch.Generator().manual_seed(0)
    image = torch.randn(1, 3, h, w, generator=g)
    depth = torch.rand(1, 2, h, w, generator=g)
    seg = torch.randn(1, cfg["seg_channels"], h // 4, w // 4, generator=g)
    points = torch.randn(1, refine.point_channels(cfg), 64, 1, generator=g)
    features = _export(refiner.features, (image, depth, seg), ["image", "depth", "seg_features"],
                       ["fine", "context"])
    heads = _export(refiner.head, (points,), ["point_features"], ["logit_delta"],
                    {"point_features": {2: "n"}, "logit_delta": {2: "n"}})
    return {"refine_features.onnx": features, "refine_points.onnx": heads}


def parity(refiner: refine.Refiner, graphs: dict[str, bytes], input_hw=(288, 384),
           point_counts=(1, 37, 2500)) -> dict[str, float]:
    """Max |OpenCV DNN - PyTorch| per output on random inputs (several point counts for the MLP)."""
    import cv2

    refiner = refiner.eval()
    h, w = input_hw
    cfg = refiner.cfg
    g = torch.Generator().manual_seed(1)
    out: dict[str, float] = {}
    net = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_features.onnx"], np.uint8))
    image = torch.randn(1, 3, h, w, generator=g)
    depth = torch.rand(1, 2, h, w, generator=g)
    seg = torch.randn(1, cfg["seg_channels"], h // 4, w // 4, generator=g)
    with torch.no_grad():
        fine, context = refiner.features(image, depth, seg)
    for name, x in (("image", image), ("depth", depth), ("seg_features", seg)):
        net.setInput(x.numpy(), name)
    got = net.forward(["fine", "context"])
    out["fine"] = float(np.abs(got[0] - fine.numpy()).max())
    out["context"] = float(np.abs(got[1] - context.numpy()).max())
    net = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_points.onnx"], np.uint8))
    out["logit_delta"] = 0.0
    for n in point_counts:
        x = torch.randn(1, refine.point_channels(cfg), n, 1, generator=g)
        with torch.no_grad():
            want = refiner.head(x).numpy()
        net.setInput(x.numpy(), "point_features")
        out["logit_delta"] = max(out["logit_delta"], float(np.abs(net.forward("logit_delta") - want).max()))
    return out


def _ms_per_call(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3


def bench(refiner: refine.Refiner, graphs: dict[str, bytes], points: int, input_hw=(288, 384)) -> dict:
    """Milliseconds per call of each graph in OpenCV DNN: the frame's features, the point MLP at
    ``points`` points."""
    import cv2

    h, w = input_hw
    cfg = refiner.cfg
    rng = np.random.default_rng(0)
    feat = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_features.onnx"], np.uint8))
    heads = cv2.dnn.readNetFromONNX(np.frombuffer(graphs["refine_points.onnx"], np.uint8))
    inputs = {"image": rng.standard_normal((1, 3, h, w), np.float32),
              "depth": rng.random((1, 2, h, w), np.float32),
              "seg_features": rng.standard_normal((1, cfg["seg_channels"], h // 4, w // 4), np.float32)}
    x = rng.standard_normal((1, refine.point_channels(cfg), points, 1), np.float32)

    def run_features():
        for name, value in inputs.items():
            feat.setInput(value, name)
        feat.forward(["fine", "context"])

    def run_points():
        heads.setInput(x, "point_features")
        heads.forward("logit_delta")

    return {"features_ms": _ms_per_call(run_features, 10), "points_ms": _ms_per_call(run_points, 50)}


def band_sizes(cache_dir: str, scenes: int, camera_hw=(480, 640), band_px: int = 7) -> np.ndarray:
    """Band points per mask (refine.band_points) over the first ``scenes`` scenes of a
    ``train_refine cache`` folder."""
    sizes = []
    for path in sorted(glob.glob(os.path.join(cache_dir, "[0-9][0-9][0-9][0-9][0-9].npz")))[:scenes]:
        for logits in np.load(path)["logits"].astype(np.float32):
            sizes.append(len(refine.band_points(refine.coarse_at_camera(logits, camera_hw), band_px)[0]))
    return np.asarray(sizes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.refine_export",
                                     description="export a refiner, check parity and time its graphs in OpenCV DNN")
    parser.add_argument("--refiner", required=True, help="refiner.pt (train_refine)")
    parser.add_argument("--out", help="also write the two graphs into this folder")
    parser.add_argument("--cache", help="a train_refine cache folder: band points per mask from its scenes")
    parser.add_argument("--scenes", type=int, default=10, help="scenes of --cache to count (default 10)")
    parser.add_argument("--points", type=int, default=7000, help="points per mask without --cache (default 7000)")
    parser.add_argument("--masks", type=int, default=24, help="masks a frame for the total (default 24)")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    import cv2

    cv2.setNumThreads(args.threads)
    try:
        refiner = refine.load(args.refiner)
    except (FileNotFoundError, ValueError) as e:
        print(f"refine_export: {e}", file=sys.stderr)
        return 2
    graphs = export_refiner(refiner)
    diffs = parity(refiner, graphs)
    print("refine_export: parity " + " ".join(f"{k}={v:.2e}" for k, v in diffs.items()))
    if max(diffs.values()) > 1e-4:
        print("refine_export: OpenCV DNN differs from PyTorch by more than 1e-4", file=sys.stderr)
        return 1
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        for name, blob in graphs.items():
            with open(os.path.join(args.out, name), "wb") as f:
                f.write(blob)
    points = args.points
    if args.cache:
        sizes = band_sizes(args.cache, args.scenes, band_px=refiner.cfg["band_px"])
        if len(sizes) == 0:
            print(f"refine_export: {args.cache}: no cached scenes", file=sys.stderr)
            return 2
        points = int(np.median(sizes))
        print(f"refine_export: band points per mask over {len(sizes)} masks of {args.scenes} scenes: "
              f"median {points} p90 {int(np.percentile(sizes, 90))}")
    t = bench(refiner, graphs, points)
    print(f"refine_export: features_ms={t['features_ms']:.1f} points_ms={t['points_ms']:.2f} (N={points}) "
          f"frame_ms={t['features_ms'] + args.masks * t['points_ms']:.1f} (masks={args.masks}, threads={args.threads})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
