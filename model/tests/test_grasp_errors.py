"""Why top grasps fail (grasp_errors.py), on grasps whose answers are worked out by hand."""

import numpy as np
import pytest

from cranepick_model import grasp_errors, metrics

GT = np.array([[50.0, 50.0, 20.0, 10.0, 90.0]])  # x, y, w, h, theta_deg


def test_each_failure_has_one_reason():
    assert grasp_errors.failure_reason(GT[0], GT) is None
    assert grasp_errors.failure_reason(np.array([50.0, 50.0, 20.0, 10.0, 30.0]), GT) == "angle"  # 60 deg off
    assert grasp_errors.failure_reason(np.array([90.0, 50.0, 20.0, 10.0, 95.0]), GT) == "overlap"  # 40 px away
    assert grasp_errors.failure_reason(np.array([90.0, 50.0, 20.0, 10.0, 0.0]), GT) == "both"


def test_the_summary_splits_the_failures_and_counts_correct_grasps_ranked_below():
    errors = grasp_errors.GraspErrors()
    errors.add(np.array([GT[0]]), GT)  # right
    errors.add(np.array([[50.0, 50.0, 20.0, 10.0, 30.0], GT[0]]), GT)  # angle, a correct one second
    errors.add(np.array([[90.0, 50.0, 20.0, 10.0, 95.0]]), GT)  # overlap, nothing else
    errors.add(np.zeros((0, 5)), GT)  # not detected: not counted
    s = errors.summary()
    assert s["detected"] == 3 and s["failed"] == 2
    assert s["grasp_acc"] == pytest.approx(1 / 3)
    assert s["share"] == {"angle": 0.5, "overlap": 0.5, "both": 0.0}
    assert s["ranked_below_share"] == 0.5
    assert s["grasp_acc_if_ranked_right"] == pytest.approx(2 / 3)
    assert s["angle_error_p50_deg"] == pytest.approx((60.0 + 5.0) / 2)
    assert "2 of 3 top grasps fail" in grasp_errors.format_line(s)


def test_evaluation_feeds_it_the_grasps_it_scores():
    inst = np.zeros((100, 100), np.int32)
    inst[40:60, 20:80] = 1
    errors = grasp_errors.GraspErrors()
    ev = metrics.Evaluation(None, None, errors)
    preds = np.array([[50.0, 50.0, 20.0, 10.0, 30.0], GT[0]])
    ev.add(pred_grasps=preds, pred_scores=[0.9, 0.5], pred_masks=None, pred_foreground=inst > 0, gt_grasps=GT,
           gt_instances=inst)
    s = ev.summary()
    assert s["grasp_acc"] == s["grasp_errors"]["grasp_acc"] == 0.0
    assert s["grasp_errors"]["ranked_below_share"] == 1.0
