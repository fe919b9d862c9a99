"""Where the grasp accuracy goes: why each detected object's top-scoring grasp fails the Jaccard
criterion (:func:`metrics.grasp_is_correct`: rotated IoU > 0.25 with a ground-truth grasp of the
object whose angle differs by < 30 deg), and whether a correct one was among its other grasps.

A failed top grasp is put in one place:

* ``angle``: some ground-truth grasp overlaps it enough (IoU > 0.25), but none of those within 30 deg;
* ``overlap``: some ground-truth grasp is within 30 deg, but none of those overlaps it enough;
* ``both``: no ground-truth grasp does either;
* (beside that) ``ranked_below``: another grasp predicted on the same object would have passed, so a
  better score order alone would have made it right.
"""

from __future__ import annotations

import numpy as np

from . import geometry
from .metrics import ANGLE_THRESHOLD_DEG, IOU_THRESHOLD, grasp_is_correct

REASONS = ("angle", "overlap", "both")


def failure_reason(pred, gt_grasps) -> str | None:
    """None where ``pred`` (5,) passes against ``gt_grasps`` (G, 5), else one of :data:`REASONS`."""
    gt_grasps = np.asarray(gt_grasps, np.float64).reshape(-1, 5)
    angle_ok = np.array([geometry.angle_difference_deg(pred[4], g[4]) < ANGLE_THRESHOLD_DEG for g in gt_grasps])
    iou_ok = np.array([geometry.rotated_iou(pred, g) > IOU_THRESHOLD for g in gt_grasps])
    if (angle_ok & iou_ok).any():
        return None
    if iou_ok.any():
        return "angle"
    if angle_ok.any():
        return "overlap"
    return "both"


class GraspErrors:
    """Accumulates the top grasps of detected objects; :meth:`summary` reports the split."""

    def __init__(self):
        self.detected = 0
        self.failed = {r: 0 for r in REASONS}
        self.ranked_below = 0
        self.angle_errors_deg: list[float] = []  # of failed top grasps: to the nearest ground-truth angle
        self.rank_of_first_correct: list[int] = []

    def add(self, preds_on_object: np.ndarray, gt_grasps: np.ndarray) -> None:
        """``preds_on_object`` (K, 5): the grasps predicted on one object, best score first."""
        preds_on_object = np.asarray(preds_on_object, np.float64).reshape(-1, 5)
        if len(preds_on_object) == 0:
            return
        self.detected += 1
        reason = failure_reason(preds_on_object[0], gt_grasps)
        if reason is None:
            return
        self.failed[reason] += 1
        gts = np.asarray(gt_grasps, np.float64).reshape(-1, 5)
        self.angle_errors_deg.append(min(geometry.angle_difference_deg(preds_on_object[0][4], g[4]) for g in gts))
        for k, p in enumerate(preds_on_object[1:], start=1):
            if grasp_is_correct(p, gts):
                self.ranked_below += 1
                self.rank_of_first_correct.append(k)
                break

    def summary(self) -> dict:
        failed = sum(self.failed.values())
        out = {"detected": self.detected, "failed": failed,
               "grasp_acc": 1 - failed / self.detected if self.detected else 0.0,
               "share": {r: (self.failed[r] / failed if failed else 0.0) for r in REASONS},
               "ranked_below_share": self.ranked_below / failed if failed else 0.0,
               "grasp_acc_if_ranked_right": (1 - (failed - self.ranked_below) / self.detected) if self.detected else 0.0}
        if self.angle_errors_deg:
            out["angle_error_p50_deg"] = float(np.median(self.angle_errors_deg))
        if self.rank_of_first_correct:
            out["first_correct_rank_p50"] = float(np.median(self.rank_of_first_correct))
        return out


def format_line(summary: dict) -> str:
    if not summary.get("failed"):
        return f"grasp errors: {summary.get('detected', 0)} detected objects, none failed"
    s = summary["share"]
    line = (f"grasp errors: {summary['failed']} of {summary['detected']} top grasps fail: angle "
            f"{100 * s['angle']:.1f} %, overlap {100 * s['overlap']:.1f} %, both {100 * s['both']:.1f} %; "
            f"a correct one ranked below in {100 * summary['ranked_below_share']:.1f} % "
            f"(grasp_acc {summary['grasp_acc_if_ranked_right']:.4f} if ranked right)")
    if "angle_error_p50_deg" in summary:
        line += f"; nearest true angle p50 {summary['angle_error_p50_deg']:.1f} deg"
    return line
