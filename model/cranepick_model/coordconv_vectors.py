"""Writes the shared CoordConv test vectors (tests/data/coordconv_vectors.json), which the Python
tests and the C++ detection tests both check against.

    cd model && /usr/bin/python3 -m cranepick_model.coordconv_vectors --out ../tests/data/coordconv_vectors.json

Each case gives the input-resolution depth in metres (``null`` = invalid/NaN), the stride, the point
proposal in input pixels and the parameters; expected are the normalised cell depth
(:func:`coordconv.feature_depth`) and the maps (K, h, w) of every variant, rounded to 7 decimals.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from . import coordconv


def _cases():
    rng = np.random.default_rng(20240501)
    cases = []
    # 1: a ramp with a log-like ridge and invalid pixels, point on the ridge
    h, w, s = 16, 24, 4
    yy, xx = np.mgrid[0:h, 0:w]
    depth = 2.0 + 0.01 * xx - 0.3 * (np.abs(yy - 7.5) < 3)
    depth[0, 0:5] = np.nan
    depth[12:16, 20:24] = np.nan  # a whole cell without valid pixels -> 1.0
    depth[5, 9] = 0.0  # zero is invalid as well
    cases.append({"name": "ridge_with_holes", "depth_m": depth, "stride": s, "point_xy": [10.0, 7.0],
                  "radius_px": 12.0, "alpha": 3.0, "beta": 2.0, "depth_min_m": 0.5, "depth_max_m": 3.5,
                  "focal_px": 100.0, "axis_theta_deg": 35.0})
    # 2: random depth, point near a corner (clamped maps), out-of-range depths (clip to [0, 1])
    depth = rng.uniform(0.2, 4.0, (12, 16))
    depth[rng.random(depth.shape) < 0.1] = np.nan
    cases.append({"name": "random_out_of_range", "depth_m": depth, "stride": 4, "point_xy": [1.5, 10.25],
                  "radius_px": 6.0, "alpha": 8.0, "beta": 1.0, "depth_min_m": 0.5, "depth_max_m": 3.5,
                  "focal_px": 60.0, "axis_theta_deg": 175.0})
    # 3: stride 2, point outside the image (cell index clamped)
    depth = 1.0 + 0.05 * rng.standard_normal((8, 10))
    cases.append({"name": "stride2_point_outside", "depth_m": depth, "stride": 2, "point_xy": [25.0, -3.0],
                  "radius_px": 20.0, "alpha": 10.0, "beta": 3.0, "depth_min_m": 0.8, "depth_max_m": 1.3,
                  "focal_px": 50.0, "axis_theta_deg": 90.0})
    return cases


def build_vectors() -> dict:
    out = {"description": "Depth-aware CoordConv test vectors (cranepick_model.coordconv, DESIGN.md section 3). "
                          "depth_m: input-resolution depth in metres, null = invalid. feature_depth: normalised cell "
                          "depth. maps[variant]: K x h x w, channel order as in coordconv.py. axis_maps: the grasp-axis maps (A_across, "
                          "A_along) for closing direction axis_theta_deg. Tolerance 1e-5.",
           "variants": {v: coordconv.num_channels(v) for v in coordconv.CHANNELS},
           "cases": []}
    for case in _cases():
        depth = case["depth_m"]
        feat = coordconv.feature_depth(depth, case["stride"], case["depth_min_m"], case["depth_max_m"])
        maps = {}
        for variant in coordconv.CHANNELS:
            m = coordconv.coordconv_maps(feat, case["point_xy"], variant=variant, stride=case["stride"],
                                         radius_px=case["radius_px"], alpha=case["alpha"], beta=case["beta"],
                                         depth_min_m=case["depth_min_m"], depth_max_m=case["depth_max_m"],
                                         focal_px=case["focal_px"])
            maps[variant] = np.round(m.astype(np.float64), 7).tolist()
        entry = {k: v for k, v in case.items() if k != "depth_m"}
        entry["depth_m"] = [[None if not np.isfinite(v) else round(float(v), 7) for v in row] for row in depth]
        entry["feature_depth"] = np.round(feat.astype(np.float64), 7).tolist()
        entry["maps"] = maps
        entry["axis_maps"] = np.round(coordconv.axis_maps(feat.shape, case["point_xy"], np.deg2rad(case["axis_theta_deg"]),
                                                          stride=case["stride"], radius_px=case["radius_px"])
                                      .astype(np.float64), 7).tolist()
        out["cases"].append(entry)
    return out


def depth_from_json(rows) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in rows], np.float64)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.coordconv_vectors", description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(build_vectors(), f, indent=None, separators=(",", ":"))
        f.write("\n")
    print(f"coordconv_vectors: wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
