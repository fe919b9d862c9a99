import numpy as np
import pytest

from cranepick_model import geometry


def test_bins_follow_the_design_convention():
    assert geometry.angle_to_bin([0.0, 9.99, 10.0, 179.9, 180.0, -5.0]).tolist() == [0, 0, 1, 17, 0, 17]
    assert geometry.bin_to_angle([0, 17]).tolist() == [5.0, 175.0]


def test_angle_difference_wraps_at_180():
    assert geometry.angle_difference_deg(178.0, 2.0) == pytest.approx(4.0)
    assert geometry.angle_difference_deg(90.0, 0.0) == pytest.approx(90.0)
    assert geometry.angle_difference_deg(10.0, 350.0) == pytest.approx(20.0)


def test_corners_of_a_known_rectangle():
    # theta = 90: closing direction points up on screen (-y); w along it, h along x
    c = geometry.grasp_corners([[10, 20, 8, 4, 90.0]])[0]
    np.testing.assert_allclose(c, [[12, 24], [12, 16], [8, 16], [8, 24]], atol=1e-9)
    # theta = 0, closing along +x
    c = geometry.grasp_corners([[0, 0, 8, 4, 0.0]])[0]
    np.testing.assert_allclose(c, [[-4, 2], [4, 2], [4, -2], [-4, -2]], atol=1e-9)


def test_corners_round_trip():
    rng = np.random.default_rng(0)
    g = np.column_stack([rng.uniform(0, 100, 20), rng.uniform(0, 100, 20), rng.uniform(5, 40, 20),
                         rng.uniform(5, 40, 20), rng.uniform(0, 180, 20)])
    np.testing.assert_allclose(geometry.grasps_from_corners(geometry.grasp_corners(g)), g, atol=1e-9)


def test_rotated_iou_hand_cases():
    assert geometry.rotated_iou([0, 0, 2, 2, 0], [1, 0, 2, 2, 0]) == pytest.approx(1 / 3)
    assert geometry.rotated_iou([0, 0, 4, 1, 0], [0, 0, 4, 1, 90]) == pytest.approx(1 / 7)
    # a square and the same square turned by 45 deg: octagon 8 (sqrt 2 - 1) over 8 - octagon
    octagon = 8 * (np.sqrt(2) - 1)
    assert geometry.rotated_iou([0, 0, 2, 2, 0], [0, 0, 2, 2, 45]) == pytest.approx(octagon / (8 - octagon))
    assert geometry.rotated_iou([0, 0, 2, 2, 0], [10, 0, 2, 2, 0]) == 0.0
    assert geometry.rotated_iou([5, 5, 10, 3, 30], [5, 5, 10, 3, 210]) == pytest.approx(1.0)
