"""The instance-IoU breakdown on drawn scenes whose answers are counted by hand."""

import numpy as np
import pytest

from cranepick_model import mask_errors, metrics


def _scene():
    inst = np.zeros((60, 80), np.int32)
    inst[10:30, 10:50] = 1  # the log scored: 20 px wide, 40 long
    inst[30:40, 10:50] = 2  # a neighbour touching it from below
    inst[50:58, 60:76] = 3  # a log lying apart
    return inst


def _errors(pred, obj=1):
    counts = mask_errors.classify(pred, _scene(), obj)
    return {k: v for k, v in counts.items() if k in mask_errors.CATEGORIES and v}


def test_a_perfect_mask_has_no_errors():
    inst = _scene()
    counts = mask_errors.classify(inst == 1, inst, 1)
    assert counts["intersection"] == counts["union"] == 800
    assert _errors(inst == 1) == {}


def test_a_mask_one_pixel_too_thin_loses_only_in_the_band():
    pred = np.zeros((60, 80), bool)
    pred[11:29, 11:49] = True
    assert _errors(pred) == {"band_missed": 800 - 18 * 38}


def test_leakage_onto_the_touching_neighbour_beyond_the_band():
    inst = _scene()
    pred = (inst == 1) | (inst == 2)
    # rows 30-32 lie within 3 px of the log's edge, rows 33-39 beyond it
    assert _errors(pred) == {"band_extra": 3 * 40, "other_log_touching": 7 * 40}


def test_leakage_onto_a_log_apart_background_and_a_hole():
    inst = _scene()
    pred = (inst == 1) | (inst == 3)
    pred[45:49, 0:5] = True         # a blob on the floor
    pred[15:25, 20:40] = False      # a hole 5 px or more inside the edge
    assert _errors(pred) == {"other_log_apart": 8 * 16, "background": 4 * 5, "missing_interior": 10 * 20}


def test_shares_and_what_each_part_would_give():
    inst = _scene()
    breakdown = mask_errors.MaskErrorBreakdown()
    breakdown.add((inst == 1) | (inst == 2), inst, 1)   # IoU 800/1200
    thin = np.zeros_like(inst, bool)
    thin[11:29, 11:49] = True
    breakdown.add(thin, inst, 1)                        # IoU 684/800
    s = breakdown.summary()
    assert s["pairs"] == 2
    assert s["miou"] == pytest.approx((800 / 1200 + 684 / 800) / 2)
    lost = {"band_extra": 120 / 1200, "other_log_touching": 280 / 1200, "band_missed": 116 / 800}
    total = sum(lost.values())
    for category, value in lost.items():
        assert s["share"][category] == pytest.approx(value / total)
    assert sum(s["share"].values()) == pytest.approx(1.0)
    assert s["miou_if_right"]["other_log_touching"] == pytest.approx((800 / 920 + 684 / 800) / 2)
    assert s["groups"]["boundary band"]["miou_if_right"] == pytest.approx((800 / 1080 + 1.0) / 2)
    assert s["miou_band_and_leakage_right"] == pytest.approx(1.0)
    assert s["by_touching"] == {"touching": {"pairs": 2, "miou": pytest.approx(s["miou"])}}
    assert list(s["by_width"]) == ["20-30 px"]


def test_touching_and_width():
    inst = _scene()
    assert mask_errors.touches_another(inst, 1) and mask_errors.touches_another(inst, 2)
    assert not mask_errors.touches_another(inst, 3)
    assert mask_errors.log_width_px(inst == 1) == pytest.approx(20.0, abs=1.0)
    assert mask_errors.log_width_px(inst == 3) == pytest.approx(8.0, abs=1.0)


def test_the_grid_cap():
    gt = np.zeros((40, 40), bool)
    gt[8:24, 8:24] = True  # whole 4 px cells of a 10x10 grid: bilinear rounds off only the corners
    lost = mask_errors.through_grid(gt, (10, 10)) ^ gt
    assert sorted(map(tuple, np.argwhere(lost))) == [(8, 8), (8, 23), (23, 8), (23, 23)]
    line = np.zeros((40, 40), bool)
    line[:, 13:15] = True  # 2 px wide, half of one column of cells: no cell is mostly inside
    assert not mask_errors.through_grid(line, (10, 10)).any()
    breakdown = mask_errors.MaskErrorBreakdown(grid_wh=(10, 10))
    inst = gt.astype(np.int32) + 2 * line.astype(np.int32) * ~gt
    breakdown.add(gt, inst, 1)
    breakdown.add(inst == 2, inst, 2)
    s = breakdown.summary()
    assert s["grid_cap_iou"] == pytest.approx((252 / 256 + 0.0) / 2)
    assert "grid" in mask_errors.format_table(s)


def test_evaluation_feeds_the_breakdown_the_masks_it_scores():
    inst = _scene()
    grasps = np.array([[30, 20, 16, 6, 90.0], [20, 35, 12, 6, 90.0]])
    ev = metrics.Evaluation(mask_errors.MaskErrorBreakdown())
    masks = np.stack([(inst == 1) | (inst == 2), inst == 2])
    ev.add(pred_grasps=grasps, pred_scores=[0.9, 0.8], pred_masks=masks, pred_foreground=inst > 0,
           gt_grasps=grasps, gt_instances=inst)
    s = ev.summary()
    assert s["mask_errors"]["pairs"] == 2
    assert s["mask_errors"]["miou"] == pytest.approx(s["inst_iou"])


def test_a_mask_of_another_size_is_named():
    with pytest.raises(ValueError, match="80x60"):
        mask_errors.classify(np.zeros((10, 10), bool), _scene(), 1)


def test_the_foreground_breakdown_counts_band_pixels_and_the_grid_cap():
    """A foreground one pixel too thin along the top of the scene's logs (rows 10, 50) and one
    claimed blob far from any log: the band holds the first, not the second; the evaluation's
    fg/bg IoU is the breakdown's."""
    inst = _scene()
    pred = inst > 0
    pred[10, 10:50] = False  # 40 missed pixels on a true boundary
    pred[50, 60:76] = False  # 16 more
    pred[0:2, 70:80] = True  # 20 claimed ones, 8 rows or more from any log
    errors = mask_errors.ForegroundErrors(grid_wh=(20, 15))
    ev = metrics.Evaluation(None, errors)
    ev.add(pred_grasps=np.zeros((0, 5)), pred_scores=[], pred_masks=None, pred_foreground=pred,
           gt_grasps=np.zeros((0, 5)), gt_instances=inst)
    s = errors.summary()
    assert s["wrong_pixels"] == 76
    assert s["missed_share"] == pytest.approx(56 / 76)
    assert s["share"]["band_missed"] == pytest.approx(56 / 76)
    assert s["share"]["band_extra"] == 0.0
    gt = inst > 0
    assert s["fg_iou"] == pytest.approx((gt.sum() - 56) / (gt.sum() + 20))
    assert ev.summary()["fgbg_iou"] == pytest.approx(s["fgbg_iou"])
    assert ev.summary()["foreground_errors"] == s
    # through 4 px cells the true foreground keeps all but the edges its cells cut
    assert 0.95 < s["grid_cap"]["fg_iou"] < 1.0
    line = mask_errors.format_foreground(s)
    assert "73.7 % missed" in line and "through the 20x15 grid" in line
