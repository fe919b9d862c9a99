import json
import os

import numpy as np
import pytest
import torch

from conftest import REPO_DIR
from cranepick_model import coordconv
from cranepick_model.coordconv_vectors import build_vectors, depth_from_json

VECTORS = os.path.join(REPO_DIR, "tests", "data", "coordconv_vectors.json")


@pytest.fixture(scope="module")
def vectors():
    with open(VECTORS, encoding="utf-8") as f:
        return json.load(f)


def _params(case):
    return dict(stride=case["stride"], radius_px=case["radius_px"], alpha=case["alpha"], beta=case["beta"],
                depth_min_m=case["depth_min_m"], depth_max_m=case["depth_max_m"], focal_px=case["focal_px"])


def test_vectors_cover_every_variant(vectors):
    assert set(vectors["variants"]) == set(coordconv.CHANNELS)
    assert len(vectors["cases"]) >= 3
    for case in vectors["cases"]:
        assert set(case["maps"]) == set(coordconv.CHANNELS)


def test_numpy_maps_match_shared_vectors(vectors):
    for case in vectors["cases"]:
        depth = depth_from_json(case["depth_m"])
        feat = coordconv.feature_depth(depth, case["stride"], case["depth_min_m"], case["depth_max_m"])
        np.testing.assert_allclose(feat, np.array(case["feature_depth"]), atol=1e-5, err_msg=case["name"])
        for variant, expected in case["maps"].items():
            maps = coordconv.coordconv_maps(feat, case["point_xy"], variant=variant, **_params(case))
            expected = np.array(expected, np.float64).reshape(maps.shape)
            np.testing.assert_allclose(maps, expected, atol=1e-5, err_msg=f"{case['name']} {variant}")


def test_torch_maps_match_shared_vectors(vectors):
    for case in vectors["cases"]:
        depth = torch.tensor(depth_from_json(case["depth_m"]), dtype=torch.float32)[None]
        feat = coordconv.feature_depth_torch(depth, case["stride"], case["depth_min_m"], case["depth_max_m"])
        np.testing.assert_allclose(feat[0].numpy(), np.array(case["feature_depth"]), atol=1e-5)
        points = torch.tensor([case["point_xy"]], dtype=torch.float32)
        for variant, expected in case["maps"].items():
            maps = coordconv.coordconv_maps_torch(feat, points, torch.tensor([0]), variant=variant, **_params(case))
            expected = np.array(expected, np.float64).reshape(maps.shape[1:])
            np.testing.assert_allclose(maps[0].numpy(), expected, atol=1e-5, err_msg=f"{case['name']} {variant}")


def test_committed_vectors_are_current(vectors):
    fresh = build_vectors()
    for old, new in zip(vectors["cases"], fresh["cases"]):
        for variant in coordconv.CHANNELS:
            np.testing.assert_allclose(np.array(old["maps"][variant]), np.array(new["maps"][variant]), atol=1e-6)


def test_feature_depth_by_hand():
    depth = np.array([[1.0, np.nan, 5.0, 5.0],
                      [2.0, 0.0, 5.0, 5.0],
                      [np.nan, np.nan, 2.0, 2.0],
                      [np.nan, np.nan, 2.0, 2.0]])
    feat = coordconv.feature_depth(depth, 2, depth_min_m=1.0, depth_max_m=3.0)
    # block (0,0): valid 1.0 -> 0 and 2.0 -> 0.5, mean 0.25; (0,1): 5.0 clipped to 1; (1,0): no valid -> 1; (1,1): 0.5
    np.testing.assert_allclose(feat, [[0.25, 1.0], [1.0, 0.5]])


def test_default_variant_by_hand():
    feat = np.array([[0.2, 0.4], [0.6, 0.3]], np.float32)
    maps = coordconv.coordconv_maps(feat, (1.0, 1.0), variant="rel+ddist+f25d", stride=2, radius_px=4.0, alpha=2.0)
    # cells stand for pixels 0.5 and 2.5; the point (1, 1) lies in cell (0, 0), D(p) = 0.2
    x = np.array([[-0.125, 0.375], [-0.125, 0.375]])
    y = np.array([[-0.125, -0.125], [0.375, 0.375]])
    d = 2.0 * (feat - 0.2)
    np.testing.assert_allclose(maps[0], x, atol=1e-7)
    np.testing.assert_allclose(maps[1], y, atol=1e-7)
    np.testing.assert_allclose(maps[2], np.clip(d, -1, 1), atol=1e-7)
    np.testing.assert_allclose(maps[3], np.clip(np.sqrt(x ** 2 + y ** 2 + d ** 2), -1, 1), atol=1e-7)
    assert maps.max() <= 1.0 and maps[2, 1, 0] == pytest.approx(0.8)


def test_torch_batched_equals_numpy_on_random_input():
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.4, 3.8, (2, 32, 48)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = np.nan
    feats = coordconv.feature_depth_torch(torch.from_numpy(depth), 4, 0.5, 3.5)
    points = torch.tensor([[3.0, 4.0], [40.5, 30.0], [20.0, 12.0]])
    batch = torch.tensor([0, 1, 1])
    for variant in coordconv.CHANNELS:
        maps = coordconv.coordconv_maps_torch(feats, points, batch, variant=variant, stride=4, radius_px=10.0,
                                              alpha=5.0, beta=2.0, depth_min_m=0.5, depth_max_m=3.5, focal_px=80.0)
        assert maps.shape == (3, coordconv.num_channels(variant), 8, 12)
        for i in range(3):
            feat_np = coordconv.feature_depth(depth[batch[i]], 4, 0.5, 3.5)
            ref = coordconv.coordconv_maps(feat_np, points[i].tolist(), variant=variant, stride=4, radius_px=10.0,
                                           alpha=5.0, beta=2.0, depth_min_m=0.5, depth_max_m=3.5, focal_px=80.0)
            np.testing.assert_allclose(maps[i].numpy(), ref, atol=1e-5)


def test_unknown_variant_is_refused():
    with pytest.raises(ValueError, match="unknown CoordConv variant"):
        coordconv.num_channels("rel+xyz")


def test_axis_maps_match_shared_vectors(vectors):
    for case in vectors["cases"]:
        shape = np.array(case["feature_depth"]).shape
        got = coordconv.axis_maps(shape, case["point_xy"], np.deg2rad(case["axis_theta_deg"]), stride=case["stride"],
                                  radius_px=case["radius_px"])
        np.testing.assert_allclose(got, np.array(case["axis_maps"]), atol=1e-5, err_msg=case["name"])


def test_axis_maps_by_hand():
    # closing direction along +x (theta 0): across = |dx| / R, along = |dy| / R, cell centres at 1.5 + 4 k
    maps = coordconv.axis_maps((2, 3), (1.5, 1.5), 0.0, stride=4, radius_px=8.0)
    np.testing.assert_allclose(maps[0], [[0.0, 0.5, 1.0], [0.0, 0.5, 1.0]])
    np.testing.assert_allclose(maps[1], [[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]])
    # theta 90 deg closes along the screen's up direction: across and along swap
    turned = coordconv.axis_maps((2, 3), (1.5, 1.5), np.pi / 2, stride=4, radius_px=8.0)
    np.testing.assert_allclose(turned[0], maps[1], atol=1e-7)
    np.testing.assert_allclose(turned[1], maps[0], atol=1e-7)
    # theta and theta + 180 deg are the same grasp
    np.testing.assert_allclose(coordconv.axis_maps((5, 6), (7.0, 3.0), 0.3, stride=4, radius_px=10.0),
                               coordconv.axis_maps((5, 6), (7.0, 3.0), 0.3 + np.pi, stride=4, radius_px=10.0), atol=1e-6)


def test_axis_maps_torch_equal_numpy():
    rng = np.random.default_rng(5)
    points = rng.uniform(-10, 60, (4, 2)).astype(np.float32)
    thetas = rng.uniform(0, np.pi, 4).astype(np.float32)
    got = coordconv.axis_maps_torch((9, 13), torch.from_numpy(points), torch.from_numpy(thetas), stride=4,
                                    radius_px=30.0).numpy()
    for i in range(4):
        np.testing.assert_allclose(got[i], coordconv.axis_maps((9, 13), points[i], float(thetas[i]), stride=4,
                                                               radius_px=30.0), atol=1e-5)
