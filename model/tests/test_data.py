import cv2
import numpy as np
import pytest

from conftest import tiny_scenes
from cranepick_model import data, geometry, synthetic


def test_synthetic_scene_layout():
    s = synthetic.synthetic_scene(np.random.default_rng(1), width=320, height=240, num_logs=5)
    assert s["rgb"].shape == (240, 320, 3) and s["rgb"].dtype == np.uint8
    assert s["depth"].dtype == np.float32 and np.isnan(s["depth"]).any()
    assert s["instances"].dtype == np.int32 and s["instances"].max() <= 5
    ids = data.grasp_object_ids(s["grasps"], s["instances"])
    assert len(s["grasps"]) > 0 and (ids > 0).all()


def test_input_affine_matches_cv2_resize():
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    a = data.input_affine((48, 64), (24, 32))
    warped = cv2.warpAffine(rgb, a, (32, 24), flags=cv2.INTER_LINEAR)
    resized = cv2.resize(rgb, (32, 24), interpolation=cv2.INTER_LINEAR)
    assert np.abs(warped.astype(int) - resized.astype(int)).max() <= 1


def test_augmentation_moves_image_masks_and_grasps_together(tiny_cfg):
    scene = tiny_scenes(1, seed=4, num_logs=3)[0]
    ids_before = data.grasp_object_ids(scene["grasps"], scene["instances"])
    rng = np.random.default_rng(3)
    for _ in range(5):
        s = data.prepare(scene, tiny_cfg, rng)
        g = s["grasps"]
        assert len(g) > 0
        # every grasp centre still lies on a log, and the log keeps its closing direction across its axis
        on = data.grasp_object_ids(g, s["instances"])
        assert (on > 0).mean() > 0.9
        assert set(on[on > 0]) <= set(ids_before)
        # widths scale with the image (x 0.5 here), angles stay in [0, 180)
        assert (g[:, 4] >= 0).all() and (g[:, 4] < 180).all()
        assert np.median(g[:, 2]) == pytest.approx(np.median(scene["grasps"][:, 2]) * 0.5, rel=0.2)


def test_rotation_turns_grasp_angles():
    scene = tiny_scenes(1, seed=4, num_logs=1)[0]
    affine = data.input_affine((192, 256), (96, 128), angle_deg=30.0)
    g = data.transform_grasps(scene["grasps"], affine)
    diff = geometry.angle_difference_deg(g[:, 4], scene["grasps"][:, 4] + 30.0)
    assert diff.max() < 1e-3


def test_point_proposals_lie_on_their_instances():
    inst = np.zeros((20, 20), np.int64)
    inst[2:6, 2:18] = 3
    inst[10:12, 0:3] = 4  # 6 pixels: too small to be sampled
    pts, ids = data.sample_point_proposals(inst, 9, np.random.default_rng(0))
    assert pts.shape == (9, 2) and (ids == 3).all()
    assert all(inst[int(y), int(x)] == 3 for x, y in pts)
    pts, ids = data.sample_point_proposals(np.zeros((5, 5), np.int64), 9, np.random.default_rng(0))
    assert pts.shape == (0, 2)


def test_collate_layout(tiny_cfg):
    rng = np.random.default_rng(0)
    batch = data.collate([data.prepare(s, tiny_cfg, rng) for s in tiny_scenes(2)])
    p = tiny_cfg["instance"]["proposals_per_image"]
    assert batch["image"].shape == (2, 3, 96, 128)
    assert batch["depth"].shape == (2, 96, 128) and batch["semantic"].shape == (2, 96, 128)
    assert batch["points"].shape == (2 * p, 2) and batch["point_batch"].tolist() == [0] * p + [1] * p
    assert batch["point_masks"].shape == (2 * p, 96, 128)
    assert batch["point_thetas"].shape == (2 * p,)
    assert ((batch["point_thetas"] >= 0) & (batch["point_thetas"] < np.pi)).all()
    for boxes, labels in zip(batch["gt_boxes"], batch["gt_labels"]):
        assert boxes.shape[1] == 4 and ((labels >= 1) & (labels <= 18)).all()
    # each point lies on its own target mask
    for (x, y), m in zip(batch["points"].long().tolist(), batch["point_masks"]):
        assert m[y, x] == 1


def test_normalise_image():
    img = np.full((2, 2, 3), 255, np.uint8)
    out = data.normalise_image(img, [0.5, 0.5, 0.5], [0.25, 0.5, 1.0])
    assert out.shape == (3, 2, 2)
    assert out[:, 0, 0].tolist() == pytest.approx([2.0, 1.0, 0.5])


def test_closing_direction_is_across_the_mask():
    bar = np.zeros((40, 60), bool)
    bar[18:22, 5:55] = True  # a log along the image x axis: the jaws close vertically
    assert data.closing_direction(bar) == pytest.approx(np.pi / 2, abs=1e-6)
    diagonal = np.zeros((60, 60), bool)
    for k in range(50):
        diagonal[55 - k, 5 + k] = diagonal[54 - k, 5 + k] = True  # rising to the right on screen: axis 45 deg
    assert data.closing_direction(diagonal) == pytest.approx(np.deg2rad(135), abs=1e-3)
    upright = bar.T  # along the image y axis: the jaws close along x
    assert min(data.closing_direction(upright), np.pi - data.closing_direction(upright)) == pytest.approx(0, abs=1e-6)
