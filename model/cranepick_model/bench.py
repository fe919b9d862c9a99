"""Inference timings of an exported model in OpenCV DNN (prints figures; never passes or fails).

    cd model && /usr/bin/python3 -m cranepick_model.bench --weights weights/default [--repeats 10]

Times each graph on random inputs of the manifest's shapes (2 OpenCV threads; the instance head as
the runtime runs it: its once-per-frame part, then one mask), and the whole
reference pipeline on a synthetic 640x480 scene, and ends with one ``bench:`` line.
"""

from __future__ import annotations

import argparse
import sys
import time

import cv2
import numpy as np

from . import runtime, synthetic


def _median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--weights", required=True)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args(argv)
    cv2.setNumThreads(2)
    try:
        manifest = runtime.load_manifest(args.weights)
        engine = runtime.OpenCVEngine(args.weights, manifest)
    except (FileNotFoundError, ValueError) as e:
        print(f"bench: {e}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    g = manifest["graphs"]
    image = rng.standard_normal(g["trunk"]["inputs"]["image"]).astype(np.float32)
    rois_shape = list(g["grasp_head"]["inputs"]["roi_features"])
    rois_shape[0] = 150
    rois = rng.standard_normal(rois_shape).astype(np.float32)
    ins = g["instance_head"]["inputs"]
    seg = rng.standard_normal(ins["seg_features"]).astype(np.float32)
    maps = rng.uniform(-1, 1, ins["coord_maps"]).astype(np.float32)
    desc = rng.standard_normal(ins["descriptor"]).astype(np.float32)
    trunk_ms = _median_ms(lambda: engine.trunk(image), args.repeats)
    head_ms = _median_ms(lambda: engine.grasp_head(rois), args.repeats)
    context_ms = _median_ms(lambda: engine.instance_context(seg), args.repeats)
    context = engine.instance_context(seg)
    inst_ms = _median_ms(lambda: engine.instance_head(context, maps, desc), args.repeats)
    scene = synthetic.synthetic_scene(rng, num_logs=8)
    pipe = runtime.Pipeline(manifest, engine)
    no_mask_ms = _median_ms(lambda: pipe(scene["rgb"], scene["depth"], with_masks=False), max(args.repeats // 2, 1))
    full_ms = _median_ms(lambda: pipe(scene["rgb"], scene["depth"]), max(args.repeats // 2, 1))
    n = len(pipe(scene["rgb"], scene["depth"])["grasps"])
    print(f"bench: trunk_ms={trunk_ms:.1f} grasp_head_150_rois_ms={head_ms:.1f} instance_shared_ms={context_ms:.1f} "
          f"instance_head_ms={inst_ms:.1f} "
          f"pipeline_no_masks_ms={no_mask_ms:.1f} pipeline_ms={full_ms:.1f} (grasps={n}, "
          f"masks={min(n, manifest['instance']['max_masks_per_image'])})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
