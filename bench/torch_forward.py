"""The PyTorch forward of an exported cranepick model on given frames (detect-bench's reference).

    /usr/bin/python3 bench/torch_forward.py --model model/weights/default --frames LIST [--threads T]
    /usr/bin/python3 bench/torch_forward.py --model model/weights/default --serve [--threads T]

LIST has one frame per line: ``<rgb.png> <depth.png> <instances>`` (depth 16-bit mm, 0 = none;
instances: how many instance masks the C++ pipeline computed on that frame). For every frame the
timed forward is what the network's modules compute, in eval mode without gradients: the trunk
on the pre-processed image, multi-scale RoIAlign and the grasp head on the frame's proposals, and
the instance head once per mask for the first ``instances`` grasps, and where the weights folder
ships a mask refiner (the manifest's ``refiner`` section with its ``checkpoint``), its features once
and its point head once per mask over the mask's points (and its foreground head once, where it
has one). Pre-processing, anchor and proposal decoding, NMS, CoordConv maps, the refiner's band and
point gathering and mask thresholds are not timed (they are not the network). The first frame is run once untimed to warm up. Prints one line per frame and ends with
``torch_forward: p50_ms=T p95_ms=T frames=N threads=T``. Prints figures; never passes or fails.

With ``--serve`` (detect-bench's way, so that graspd and PyTorch take turns on each frame) the
model is loaded once and each line read from stdin, in LIST's format, is answered on stdout with
``forward_ms=T trunk_ms=T grasp_head_ms=T instance_ms=T instances=K``, or ``error: ...`` naming what was wrong with the line; end of input
ends it. Nothing is warmed up in this mode: the caller sends warm-up lines.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _threads_argument(argv) -> str:
    """The value of --threads in argv (os.cpu_count() when absent), read before any import that
    loads OpenBLAS."""
    for i, word in enumerate(argv):
        if word == "--threads" and i + 1 < len(argv):
            return argv[i + 1]
        if word.startswith("--threads="):
            return word.split("=", 1)[1]
    return str(os.cpu_count() or 1)


# torch.set_num_threads() bounds ATen's and oneDNN's threads, not OpenBLAS's (Debian's torch does
# its BLAS calls through OpenBLAS, which starts a thread a core and spins them): unbounded, the
# "one thread" forward ran on both cores and slowed itself irregularly (detect-bench: single
# frames of 1.5 s, docs/benchmarks.md). OpenBLAS reads this when it is loaded, by numpy below.
if __name__ == "__main__":
    os.environ["OPENBLAS_NUM_THREADS"] = _threads_argument(sys.argv[1:])
    os.environ["OMP_NUM_THREADS"] = os.environ["OPENBLAS_NUM_THREADS"]

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "model"))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from cranepick_model import coordconv, data, refine, runtime  # noqa: E402
from cranepick_model.checkpoint import load_network  # noqa: E402
from cranepick_model.roi_head import multiscale_roi_align, postprocess  # noqa: E402
from cranepick_model.rpn import flatten_level  # noqa: E402


def read_frame(rgb_path: str, depth_path: str):
    bgr = cv2.imread(rgb_path, cv2.IMREAD_COLOR)
    mm = cv2.imread(depth_path, cv2.IMREAD_UNCHANGED)
    if bgr is None or mm is None:
        raise FileNotFoundError(f"{rgb_path} or {depth_path}: missing or not an image")
    depth = mm.astype(np.float32) / 1000.0
    depth[mm == 0] = np.nan
    return bgr, depth


def load_refiner(weights_dir: str, manifest: dict):
    """The folder's refiner as PyTorch modules, or None where it ships none."""
    section = manifest.get("refiner")
    if not section or "checkpoint" not in section:
        return None
    refiner = refine.load(os.path.join(weights_dir, section["checkpoint"]))
    return refiner, float(section.get("max_abs_logit", 0.0))


@torch.no_grad()
def timed_forward(net, pipe: runtime.Pipeline, bgr, depth_m, instances: int, refiner=None) -> dict:
    """Seconds spent in the network's modules on one frame: ``total`` and its parts ``trunk``,
    ``grasp_head`` (RoIAlign and the head) and ``instance`` (every mask's instance head, and the
    refiner's modules where there is one, its foreground head included: ``refiner`` is load_refiner's)."""
    blob, depth = pipe.preprocess(bgr, depth_m)
    h, w = pipe.size
    image = torch.from_numpy(blob)
    t0 = time.perf_counter()
    out = net.trunk(image)
    spent = {"trunk": time.perf_counter() - t0, "grasp_head": 0.0, "instance": 0.0}

    levels = pipe.m["anchors"]["levels"]
    flat = [flatten_level(out[f"rpn_logits_p{k}"], out[f"rpn_deltas_p{k}"]) for k in levels]
    anchors = pipe.anchor_generator([tuple(out[f"rpn_logits_p{k}"].shape[2:]) for k in levels])
    boxes, _ = pipe.rpn.proposals([f[0] for f in flat], [f[1] for f in flat], anchors, (h, w), False)[0]
    if boxes.shape[0] == 0:
        spent["total"] = spent["trunk"]
        return spent
    feats = {f"p{k}": out[f"p{k}"] for k in pipe.roi["levels"]}
    t0 = time.perf_counter()
    rois = multiscale_roi_align(feats, [boxes], pipe.roi)
    cls, deltas = net.grasp_head(rois)
    spent["grasp_head"] = time.perf_counter() - t0

    grasps, _ = postprocess(cls, deltas, boxes, (h, w), pipe.roi)
    grasps = grasps.numpy()
    seg = out["seg_features"]
    seg_np = seg.numpy()
    depth_feat = coordconv.feature_depth(depth, pipe.stride, pipe.instance_cfg["depth_min_m"],
                                         pipe.instance_cfg["depth_max_m"])
    _, _, fh, fw = seg.shape
    if refiner is not None:
        module, max_abs_logit = refiner
        dc = torch.from_numpy(refine.depth_channels(depth, module.cfg["depth_min_m"], module.cfg["depth_max_m"])[None])
        t0 = time.perf_counter()
        fine, context = module.features(image, dc, seg)
        spent["instance"] += time.perf_counter() - t0
        fine, context = fine[0], context[0]
        to_camera = np.linalg.inv(np.vstack([data.input_affine(bgr.shape[:2], (h, w)), [0, 0, 1]]))[:2]
        camera_grasps = data.transform_grasps(grasps, to_camera)
        if module.cfg["foreground"]:  # the foreground head, once a frame on the same maps
            sem = out["sem_logits"][0].numpy()
            coarse_fg = refine.coarse_at_camera(sem[1] - sem[0], bgr.shape[:2])
            _, _, x = refine.fg_features_at(fine, context, coarse_fg, bgr, depth_m, module.cfg)
            if x is not None:
                x = x.t()[None, :, :, None].contiguous()
                t0 = time.perf_counter()
                module.fg_head(x)
                spent["instance"] += time.perf_counter() - t0
    for i in range(min(instances, len(grasps), pipe.max_masks)):
        p = grasps[i, :2]
        maps = coordconv.maps_from_config(depth_feat, p, pipe.instance_cfg, pipe.stride)
        if pipe.axis_maps:
            axis = coordconv.axis_maps(maps.shape[1:], p, np.deg2rad(float(grasps[i, 4])), stride=pipe.stride,
                                       radius_px=pipe.instance_cfg["radius_px"])
            maps = np.concatenate([maps, axis])
        row = min(max(int(np.floor(p[1] / pipe.stride)), 0), fh - 1)
        col = min(max(int(np.floor(p[0] / pipe.stride)), 0), fw - 1)
        desc = torch.from_numpy(np.ascontiguousarray(seg_np[:, :, row, col][:, :, None, None]))
        maps_t = torch.from_numpy(np.ascontiguousarray(maps[None], dtype=np.float32))
        t0 = time.perf_counter()
        logits = net.instance_head(seg, maps_t, desc)
        spent["instance"] += time.perf_counter() - t0
        if refiner is not None:
            _, _, _, x = refine.mask_points(fine, context, logits[0, 0].numpy(), camera_grasps[i], bgr, depth_m,
                                            module.cfg, max_abs_logit)
            if x is not None:
                x = x.t()[None, :, :, None].contiguous()
                t0 = time.perf_counter()
                module.head(x)
                spent["instance"] += time.perf_counter() - t0
    spent["total"] = spent["trunk"] + spent["grasp_head"] + spent["instance"]
    return spent


def parse_frame_line(line: str, where: str):
    """``<rgb> <depth> <instances>`` as (rgb, depth, instances); ValueError naming ``where``."""
    words = line.split()
    if len(words) != 3:
        raise ValueError(f"{where}: expected '<rgb> <depth> <instances>', got {line.strip()!r}")
    try:
        instances = int(words[2])
    except ValueError:
        raise ValueError(f"{where}: instances {words[2]!r} is not an integer") from None
    if instances < 0:
        raise ValueError(f"{where}: instances {instances} is negative")
    return words[0], words[1], instances


def stage_figures(spent: dict) -> str:
    """``forward_ms=T trunk_ms=T grasp_head_ms=T instance_ms=T`` of timed_forward's seconds."""
    return (f"forward_ms={1000 * spent['total']:.1f} trunk_ms={1000 * spent['trunk']:.1f} "
            f"grasp_head_ms={1000 * spent['grasp_head']:.1f} instance_ms={1000 * spent['instance']:.1f}")


def serve(net, pipe: runtime.Pipeline, refiner=None) -> int:
    """Answers frame lines from stdin until its end (--serve)."""
    for number, line in enumerate(sys.stdin, 1):
        try:
            rgb_path, depth_path, instances = parse_frame_line(line, f"stdin:{number}")
            bgr, depth = read_frame(rgb_path, depth_path)
        except (FileNotFoundError, ValueError) as e:
            print(f"error: {e}", flush=True)
            continue
        print(f"{stage_figures(timed_forward(net, pipe, bgr, depth, instances, refiner))} instances={instances}",
              flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--model", required=True, help="model directory with model.pt and manifest.json")
    parser.add_argument("--frames", help="list file: <rgb> <depth> <instances> per line")
    parser.add_argument("--serve", action="store_true", help="answer frame lines from stdin")
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--refiner", dest="refiner", action="store_true", default=True,
                        help="time the folder's mask refiner too, where it ships one (default)")
    choice.add_argument("--no-refiner", dest="refiner", action="store_false",
                        help="leave the refiner out (graspd runs without it: model.refine_masks)")
    args = parser.parse_args(argv)
    if args.serve == (args.frames is not None):
        parser.error("give exactly one of --frames LIST and --serve")
    torch.set_num_threads(args.threads)
    try:
        manifest = runtime.load_manifest(args.model)
        net, _ = load_network(os.path.join(args.model, "model.pt"))
        refiner = load_refiner(args.model, manifest) if args.refiner else None
        frames = []
        if not args.serve:
            with open(args.frames, encoding="utf-8") as f:
                for number, line in enumerate(f, 1):
                    if line.split():
                        frames.append(parse_frame_line(line, f"{args.frames}:{number}"))
    except (FileNotFoundError, ValueError) as e:
        print(f"torch_forward: {e}", file=sys.stderr)
        return 2
    if args.serve:
        return serve(net, runtime.Pipeline(manifest, runtime.TorchEngine(net)), refiner)
    if not frames:
        print(f"torch_forward: {args.frames}: no frames", file=sys.stderr)
        return 2
    pipe = runtime.Pipeline(manifest, runtime.TorchEngine(net))
    bgr, depth = read_frame(frames[0][0], frames[0][1])
    timed_forward(net, pipe, bgr, depth, frames[0][2], refiner)
    times_ms = []
    for i, (rgb_path, depth_path, instances) in enumerate(frames):
        bgr, depth = read_frame(rgb_path, depth_path)
        spent = timed_forward(net, pipe, bgr, depth, instances, refiner)
        times_ms.append(1000.0 * spent["total"])
        print(f"frame {i}: {stage_figures(spent)} instances={instances}")
    p50, p95 = np.percentile(times_ms, [50, 95])
    print(f"torch_forward: p50_ms={p50:.1f} p95_ms={p95:.1f} frames={len(times_ms)} threads={args.threads}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
