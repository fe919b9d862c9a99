import numpy as np
import pytest

from cranepick_model import metrics


def _scene():
    inst = np.zeros((40, 60), np.int32)
    inst[5:15, 5:55] = 1   # a horizontal log
    inst[20:35, 10:20] = 2  # a second object
    gt = np.array([[30, 10, 16, 6, 90.0], [40, 10, 16, 6, 90.0], [15, 27, 12, 6, 0.0]])
    return inst, gt


def test_jaccard_criterion_by_hand():
    gt = np.array([[30, 10, 16, 6, 90.0]])
    assert metrics.grasp_is_correct(np.array([30, 10, 16, 6, 90.0]), gt)
    assert metrics.grasp_is_correct(np.array([30, 10, 16, 6, 115.0]), gt)      # 25 deg off
    assert not metrics.grasp_is_correct(np.array([30, 10, 16, 6, 125.0]), gt)  # 35 deg off
    assert not metrics.grasp_is_correct(np.array([45, 10, 16, 6, 90.0]), gt)   # IoU 0
    # shifted sideways by the full jaw width (h = 6 px across the vertical closing direction): no overlap
    assert not metrics.grasp_is_correct(np.array([30, 10, 16, 6, 90.0]) + [6, 0, 0, 0, 0], gt)
    assert metrics.grasp_is_correct(np.array([31, 10, 16, 6, 90.0]), gt)


def test_angle_wrap_around():
    gt = np.array([[20, 20, 20, 8, 178.0]])
    assert metrics.grasp_is_correct(np.array([20, 20, 20, 8, 2.0]), gt)       # 4 deg across the wrap
    assert metrics.grasp_is_correct(np.array([20, 20, 20, 8, 155.0]), gt)     # 23 deg
    assert not metrics.grasp_is_correct(np.array([20, 20, 20, 8, 30.0]), gt)  # 32 deg across the wrap


def test_top_scoring_grasp_per_object_decides():
    inst, gt = _scene()
    ev = metrics.Evaluation()
    pred = np.array([[30, 10, 16, 6, 0.0],     # on object 1, wrong angle, best score
                     [40, 10, 16, 6, 90.0],    # on object 1, right, lower score
                     [15, 27, 12, 6, 5.0],     # on object 2, right
                     [58, 38, 10, 5, 0.0]])    # background
    masks = np.zeros((4,) + inst.shape, bool)
    masks[0] = inst == 1
    masks[2, 20:35, 10:15] = True  # half of object 2
    ev.add(pred_grasps=pred, pred_scores=[0.9, 0.8, 0.7, 0.95], pred_masks=masks, pred_foreground=inst > 0,
           gt_grasps=gt, gt_instances=inst)
    s = ev.summary()
    assert s["images"] == 1 and s["graspable_objects"] == 2 and s["detected_objects"] == 2
    assert s["grasp_acc"] == pytest.approx(0.5)
    assert s["grasp_recall"] == pytest.approx(1.0)
    assert s["inst_iou"] == pytest.approx((1.0 + 0.5) / 2)
    assert s["fgbg_iou"] == pytest.approx(1.0)
    assert s["top1_acc"] == 0.0  # the single best grasp lies on the background


def test_undetected_objects_lower_recall_not_accuracy():
    inst, gt = _scene()
    ev = metrics.Evaluation()
    ev.add(pred_grasps=np.array([[40, 10, 16, 6, 90.0]]), pred_scores=[0.5], pred_masks=(inst == 1)[None],
           pred_foreground=inst == 1, gt_grasps=gt, gt_instances=inst)
    s = ev.summary()
    assert s["grasp_acc"] == 1.0 and s["grasp_recall"] == 0.5 and s["top1_acc"] == 1.0
    fg_iou = (inst == 1).sum() / (inst > 0).sum()
    bg_iou = (inst == 0).sum() / (inst != 1).sum()
    assert s["fgbg_iou"] == pytest.approx((fg_iou + bg_iou) / 2)


def test_empty_predictions_and_format_line():
    inst, gt = _scene()
    ev = metrics.Evaluation()
    ev.add(pred_grasps=np.zeros((0, 5)), pred_scores=[], pred_masks=np.zeros((0,) + inst.shape, bool),
           pred_foreground=np.zeros(inst.shape, bool), gt_grasps=gt, gt_instances=inst)
    s = ev.summary()
    assert s["grasp_acc"] == 0.0 and s["inst_iou"] == 0.0 and s["grasp_recall"] == 0.0
    line = metrics.format_line(s)
    assert line.startswith("eval: images=1 grasp_acc=0.0000 inst_iou=0.0000 fgbg_iou=")


def test_mask_iou():
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2] = True
    b[1:3] = True
    assert metrics.mask_iou(a, b) == pytest.approx(4 / 12)
