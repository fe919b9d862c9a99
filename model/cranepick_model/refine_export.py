"""The refiner (:mod:`refine`) as ONNX graphs OpenCV DNN runs, parity-checked.

Two graphs, the split the C++ runtime runs (docs/model.md, "Mask refinement"), and a third where the
refiner has a foreground head:

* ``refine_features.onnx``: ``image`` (1, 3, H, W) normalised as the trunk's input, ``depth``
  (1, 2, H, W) from :func:`refine.depth_channels` of the input-resolution depth, ``seg_features``
  (1, Cs, H/4, W/4) the trunk's -> ``fine`` (1, Cf, H/2, W/2), ``context`` (1, Cc, H/4, W/4); once a frame;
* ``refine_points.onnx``: ``point_features`` (1, K, N, 1), N any -> ``logit_delta`` (1, 1, N, 1); once a
  mask, over its band's points, whose K = :func:`refine.point_channels` features the runtime gathers
  itself (bilinear samples of ``fine`` and ``context``, the raw pixel features) in
  :func:`refine.point_features`' order;
* ``refine_foreground.onnx``: ``point_features`` (1, Kf, N, 1) -> ``logit_delta`` (1, 1, N, 1); once a
  frame, over the pixels whose coarse foreground logit is near zero (:func:`refine.fg_point_features`).

``python3 -m cranepick_model.refine_export --refiner R/refiner.pt [--cache R/cache] [--into WEIGHTS]``
exports, checks parity and prints what the graphs cost in OpenCV DNN (and, with a cache, how many
band points the runtime's masks have), the figures docs/benchmarks.md quotes. ``--into`` writes the
graphs into a weights folder and its manifest's ``refiner`` section (:func:`manifest_section`), which
graspd, ``infer`` and ``evaluate`` then run.
"""

from __future__ import annotations

import argparse
import glob
import os
import shutil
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
    graphs = {"refine_features.onnx": features, "refine_points.onnx": heads}
    if cfg["foreground"]:
        fg = torch.randn(1, refine.fg_point_channels(cfg), 64, 1, generator=g)
        graphs[FILES["foreground"]] = _export(refiner.fg_head, (fg,), ["point_features"], ["logit_delta"],
                                              {"point_features": {2: "n"}, "logit_delta": {2: "n"}})
    return graphs


FILES = {"features": "refine_features.onnx", "points": "refine_points.onnx", "foreground": "refine_foreground.onnx"}


def manifest_section(refiner: refine.Refiner, input_hw, training: dict, max_abs_logit: float = 0.0) -> dict:
    """The manifest's ``refiner`` section: the two graphs, the settings the runtime's gathering needs,
    and how the refiner was trained (no paths of the machine that made it)."""
    cfg = refiner.cfg
    h, w = input_hw
    k = refine.point_channels(cfg)
    return {
        "features": {"file": FILES["features"],
                     "inputs": {"image": [1, 3, h, w], "depth": [1, 2, h, w],
                                "seg_features": [1, cfg["seg_channels"], h // 4, w // 4]},
                     "outputs": ["fine", "context"],
                     "output_shapes": {"fine": [1, cfg["fine_channels"], h // 2, w // 2],
                                       "context": [1, cfg["context_channels"], h // 4, w // 4]}},
        "points": {"file": FILES["points"], "inputs": {"point_features": [1, k, -1, 1]},
                   "outputs": ["logit_delta"]},
        **({"foreground": {"file": FILES["foreground"],
                           "inputs": {"point_features": [1, refine.fg_point_channels(cfg), -1, 1]},
                           "outputs": ["logit_delta"],
                           "max_abs_logit": float(cfg["fg_max_abs_logit"]),
                           "definition": ("once a frame, on the frame's fine and context maps: the camera pixels whose "
                                          "coarse foreground logit cv2.resize(sem[1] - sem[0], camera, INTER_LINEAR) "
                                          "lies within +-max_abs_logit; each point's features in this order: "
                                          "coarse logit, fine, context (sampled as above), colour (B, G, R) / 255 - "
                                          "0.5, clip((z - depth_min_m) / (depth_max_m - depth_min_m), 0, 1) with 1 "
                                          "where the depth is missing, has depth; foreground = coarse logit + "
                                          "logit_delta > 0 there, the coarse decision elsewhere")}}
           if cfg["foreground"] else {}),
        "band_px": int(cfg["band_px"]),
        "depth_min_m": float(cfg["depth_min_m"]),
        "depth_max_m": float(cfg["depth_max_m"]),
        "radius_px": float(cfg["radius_px"]),
        "centre_depth_half_px": 3,
        "max_abs_logit": float(max_abs_logit),
        "checkpoint": "refiner.pt",
        "definition": ("cranepick_model/refine.py and docs/model.md 'Mask refinement': once a frame, "
                       "features(image blob, depth_channels(input-size depth), seg_features) -> fine "
                       "(stride 2), context (stride 4); per mask, the camera pixels of cv2.resize(logits, "
                       "camera, INTER_LINEAR) > 0 dilated by an ellipse of 2 band_px + 1 whose coarse logit lies "
                       "within +-max_abs_logit (0: all of them; the others keep the coarse decision); each point's "
                       "features in this order: coarse logit, fine, fine - fine(centre), context, "
                       "context - context(centre), colour (B, G, R) / 255 - 0.5, depth - median depth of "
                       "the (2 centre_depth_half_px + 1)^2 window at the rounded grasp centre in dm "
                       "clamped to +-3 (0 where either is missing), has depth, |dx cos t - dy sin t| / "
                       "radius_px and |dx sin t + dy cos t| / radius_px clamped to 1.5 (t the camera "
                       "grasp's angle); maps sampled bilinearly at ((x + 0.5) / W0 * 2 - 1, ...) "
                       "with clamped borders (grid_sample, align_corners False); mask = coarse logit + "
                       "logit_delta > 0 at those points, the coarse decision elsewhere"),
        "training": training,
    }


def write_into(weights_dir: str, graphs: dict[str, bytes], section: dict, refiner_pt: str | None = None) -> None:
    """The graphs into ``weights_dir`` and ``section`` as its manifest's ``refiner``, each file
    written whole before it replaces the old one."""
    import json

    path = os.path.join(weights_dir, "manifest.json")
    with open(path, encoding="utf-8") as f:
        manifest = json.load(f)
    for key, name in FILES.items():
        if name not in graphs:  # a refiner without a foreground head: its old graph goes
            if os.path.exists(os.path.join(weights_dir, name)):
                os.remove(os.path.join(weights_dir, name))
            continue
        tmp = os.path.join(weights_dir, name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(graphs[name])
        os.replace(tmp, os.path.join(weights_dir, name))
    manifest["refiner"] = section
    if refiner_pt is not None:  # the PyTorch modules too, for detect-bench's reference forward
        shutil.copyfile(refiner_pt, os.path.join(weights_dir, section["checkpoint"] + ".tmp"))
        os.replace(os.path.join(weights_dir, section["checkpoint"] + ".tmp"),
                   os.path.join(weights_dir, section["checkpoint"]))
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def _point_graph_parity(graph: bytes, head, channels: int, point_counts, g) -> float:
    """Max |OpenCV DNN - PyTorch| of a point graph over random features at each point count."""
    import cv2

    net = cv2.dnn.readNetFromONNX(np.frombuffer(graph, np.uint8))
    worst = 0.0
    for n in point_counts:
        x = torch.randn(1, channels, n, 1, generator=g)
        with torch.no_grad():
            want = head(x).numpy()
        net.setInput(x.numpy(), "point_features")
        worst = max(worst, float(np.abs(net.forward("logit_delta") - want).max()))
    return worst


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
    out["logit_delta"] = _point_graph_parity(graphs[FILES["points"]], refiner.head, refine.point_channels(cfg),
                                             point_counts, g)
    if cfg["foreground"]:
        out["fg_logit_delta"] = _point_graph_parity(graphs[FILES["foreground"]], refiner.fg_head,
                                                    refine.fg_point_channels(cfg), point_counts, g)
    return out


def _ms_per_call(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats * 1e3


def bench(refiner: refine.Refiner, graphs: dict[str, bytes], points: int, input_hw=(288, 384),
          fg_points: int = 18000) -> dict:
    """Milliseconds per call of each graph in OpenCV DNN: the frame's features, the point MLP at
    ``points`` points, and the foreground head (where there is one) at ``fg_points``."""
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

    t = {"features_ms": _ms_per_call(run_features, 10), "points_ms": _ms_per_call(run_points, 50)}
    if cfg["foreground"]:
        fg = cv2.dnn.readNetFromONNX(np.frombuffer(graphs[FILES["foreground"]], np.uint8))
        xf = rng.standard_normal((1, refine.fg_point_channels(cfg), fg_points, 1), np.float32)

        def run_fg():
            fg.setInput(xf, "point_features")
            fg.forward("logit_delta")

        t["fg_ms"] = _ms_per_call(run_fg, 20)
    return t


CAMERA_HW = (480, 640)  # the default camera's image (deploy/config/camera.yaml)


def band_sizes(cache_dir: str, scenes: int, camera_hw=CAMERA_HW, band_px: int = 7) -> np.ndarray:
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
    parser.add_argument("--out", help="also write the graphs into this folder")
    parser.add_argument("--into", help="a weights folder: write the graphs there and add the manifest's refiner section")
    parser.add_argument("--max-abs-logit", type=float, default=0.0,
                        help="with --into: decide again only the band points whose coarse logit is within "
                             "+-this (0: all)")
    parser.add_argument("--training", default="{}",
                        help="with --into: JSON of how the refiner was trained, kept in the manifest")
    parser.add_argument("--cache", help="a train_refine cache folder: band points per mask from its scenes")
    parser.add_argument("--scenes", type=int, default=10, help="scenes of --cache to count (default 10)")
    parser.add_argument("--points", type=int, default=7000, help="points per mask without --cache (default 7000)")
    parser.add_argument("--fg-points", type=int, default=18000,
                        help="foreground points a frame (default 18000: |coarse logit| < 4, docs/benchmarks.md)")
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
    camera = refiner.cfg["fine_input"] == "camera"
    if camera and (args.into or args.out):
        print(f"refine_export: {args.refiner}: its fine map is computed from the camera image, which the "
              "C++ runtime does not feed (it gives the refiner the network's input), so it is not written "
              "(--into, --out); only the Python pipeline (evaluate --refiner) runs it. Without --into and "
              f"--out this prints its parity and timings at the camera's {CAMERA_HW[1]}x{CAMERA_HW[0]}",
              file=sys.stderr)
        return 2
    if refiner.cfg["foreground"] and refiner.cfg.get("fg_patch_px", 0) and (args.into or args.out):
        print(f"refine_export: {args.refiner}: its foreground head takes 3x3 raw patches (fg_patch_px "
              f"{refiner.cfg['fg_patch_px']}), which the C++ runtime does not gather; not written (--into, --out)",
              file=sys.stderr)
        return 2
    # A camera-image refiner's graphs at the camera's size: what it would cost (its seg_features
    # input then has camera/4 cells, not the trunk's 96x72; a 1x1 convolution, so about the same).
    input_hw = CAMERA_HW if camera else (288, 384)
    graphs = export_refiner(refiner, input_hw)
    diffs = parity(refiner, graphs, input_hw=input_hw)
    print("refine_export: parity " + " ".join(f"{k}={v:.2e}" for k, v in diffs.items()))
    if max(diffs.values()) > 1e-4:
        print("refine_export: OpenCV DNN differs from PyTorch by more than 1e-4", file=sys.stderr)
        return 1
    if args.into:
        import json

        try:
            training = json.loads(args.training)
        except json.JSONDecodeError as e:
            print(f"refine_export: --training is not JSON: {e}", file=sys.stderr)
            return 2
        state = torch.load(args.refiner, map_location="cpu")
        training = dict({k: state[k] for k in ("iterations", "split", "fg_iterations", "fg_split") if k in state},
                        **training)
        try:
            with open(os.path.join(args.into, "manifest.json"), encoding="utf-8") as f:
                size = json.load(f)["input"]
        except (OSError, ValueError, KeyError) as e:
            print(f"refine_export: --into {args.into}: no readable manifest.json with an input section ({e})",
                  file=sys.stderr)
            return 2
        if (size["height"], size["width"]) != (288, 384):
            print(f"refine_export: --into {args.into}: input {size['width']}x{size['height']}, the graphs are "
                  "exported for 384x288", file=sys.stderr)
            return 2
        write_into(args.into, graphs, manifest_section(refiner, (288, 384), training, args.max_abs_logit),
                   args.refiner)
        print(f"refine_export: wrote {', '.join(graphs)} and the manifest's refiner section into {args.into}")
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
    t = bench(refiner, graphs, points, input_hw=input_hw, fg_points=args.fg_points)
    fg = f" fg_ms={t['fg_ms']:.2f} (N={args.fg_points})" if "fg_ms" in t else ""
    print(f"refine_export: features_ms={t['features_ms']:.1f} points_ms={t['points_ms']:.2f} (N={points}){fg} "
          f"frame_ms={t['features_ms'] + args.masks * t['points_ms'] + t.get('fg_ms', 0.0):.1f} "
          f"(masks={args.masks}, threads={args.threads})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
