"""Evaluation metrics, one module for every report (evaluate, training summaries, model cards).

Per image, with ground truth objects = instance ids, *graspable* = having at least one ground-truth
grasp, and a predicted grasp *on* an object when its rounded centre lies on that object's mask:

* grasp accuracy (paper's Jaccard criterion): for each graspable object with a predicted grasp on it
  (a *detected* object), the top-scoring of those grasps is correct when some ground-truth grasp of
  the object has rotated IoU > 0.25 with it and an angle difference < 30 deg (180 deg wrap-around).
  grasp_acc = correct / detected objects (as the paper, "for all detected graspable objects").
  ``grasp_recall`` = detected / graspable objects is reported beside it.
* instance IoU: mean over detected graspable objects of the IoU between the mask predicted for the
  top-scoring grasp's centre and the object's ground-truth mask.
* fore-/background IoU: mean over the two classes of intersection / union summed over all images.
* top-1 accuracy: the fraction of images whose single best grasp is correct for the object it is on
  (what the crane actually picks).
"""

from __future__ import annotations

import numpy as np

from . import geometry

IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD_DEG = 30.0


def grasp_is_correct(pred, gt_grasps, iou_threshold: float = IOU_THRESHOLD,
                     angle_threshold_deg: float = ANGLE_THRESHOLD_DEG) -> bool:
    """Jaccard criterion of one predicted grasp (5,) against candidate ground truths (G, 5)."""
    for gt in np.asarray(gt_grasps, np.float64).reshape(-1, 5):
        if geometry.angle_difference_deg(pred[4], gt[4]) < angle_threshold_deg and \
                geometry.rotated_iou(pred, gt) > iou_threshold:
            return True
    return False


def mask_iou(pred: np.ndarray, gt: np.ndarray) -> float:
    union = np.logical_or(pred, gt).sum()
    return float(np.logical_and(pred, gt).sum() / union) if union else 1.0


def _ids_under(grasps: np.ndarray, instances: np.ndarray) -> np.ndarray:
    h, w = instances.shape
    if len(grasps) == 0:
        return np.zeros((0,), np.int64)
    cols = np.clip(np.round(grasps[:, 0]).astype(np.int64), 0, w - 1)
    rows = np.clip(np.round(grasps[:, 1]).astype(np.int64), 0, h - 1)
    inside = (grasps[:, 0] > -0.5) & (grasps[:, 0] < w - 0.5) & (grasps[:, 1] > -0.5) & (grasps[:, 1] < h - 0.5)
    return np.where(inside, instances[rows, cols], 0)


class Evaluation:
    """Accumulates the metrics over images; :meth:`add` takes one image's predictions and ground truth."""

    def __init__(self, breakdown=None, foreground_breakdown=None, grasp_breakdown=None):
        """breakdown: a mask_errors.MaskErrorBreakdown that also gets every scored mask, or None;
        foreground_breakdown: a mask_errors.ForegroundErrors that gets every image's foreground, or None;
        grasp_breakdown: a grasp_errors.GraspErrors that gets every detected object's grasps, or None."""
        self.breakdown = breakdown
        self.foreground_breakdown = foreground_breakdown
        self.grasp_breakdown = grasp_breakdown
        self.images = 0
        self.graspable = 0
        self.detected = 0
        self.correct = 0
        self.inst_ious: list[float] = []
        self.top1_correct = 0
        self.fgbg_inter = np.zeros(2)
        self.fgbg_union = np.zeros(2)

    def add(self, *, pred_grasps, pred_scores, pred_masks, pred_foreground, gt_grasps, gt_instances):
        """pred_grasps (K, 5), pred_scores (K,), pred_masks (K, H, W) bool or None (masks of the grasps, in
        the same order), pred_foreground (H, W) bool; gt_grasps (G, 5), gt_instances (H, W) int."""
        pred_grasps = np.asarray(pred_grasps, np.float64).reshape(-1, 5)
        pred_scores = np.asarray(pred_scores, np.float64).reshape(-1)
        gt_grasps = np.asarray(gt_grasps, np.float64).reshape(-1, 5)
        self.images += 1
        gt_ids = _ids_under(gt_grasps, gt_instances)
        pred_ids = _ids_under(pred_grasps, gt_instances)
        order = np.argsort(-pred_scores, kind="stable")
        for obj in np.unique(gt_ids[gt_ids > 0]):
            self.graspable += 1
            on_obj = [i for i in order if pred_ids[i] == obj]
            if not on_obj:
                continue
            best = on_obj[0]
            self.detected += 1
            self.correct += grasp_is_correct(pred_grasps[best], gt_grasps[gt_ids == obj])
            if self.grasp_breakdown is not None:
                self.grasp_breakdown.add(pred_grasps[on_obj], gt_grasps[gt_ids == obj])
            if pred_masks is not None:
                self.inst_ious.append(mask_iou(pred_masks[best], gt_instances == obj))
                if self.breakdown is not None:
                    self.breakdown.add(pred_masks[best], gt_instances, int(obj))
        if len(order) and pred_ids[order[0]] > 0:
            self.top1_correct += grasp_is_correct(pred_grasps[order[0]], gt_grasps[gt_ids == pred_ids[order[0]]])
        gt_fg = gt_instances > 0
        if self.foreground_breakdown is not None:
            self.foreground_breakdown.add(pred_foreground, gt_instances)
        for cls, (p, g) in enumerate(((~pred_foreground, ~gt_fg), (pred_foreground, gt_fg))):
            self.fgbg_inter[cls] += np.logical_and(p, g).sum()
            self.fgbg_union[cls] += np.logical_or(p, g).sum()

    def summary(self) -> dict:
        with np.errstate(invalid="ignore", divide="ignore"):
            fgbg = np.where(self.fgbg_union > 0, self.fgbg_inter / np.maximum(self.fgbg_union, 1), 1.0)
        return {
            "images": self.images,
            "grasp_acc": self.correct / self.detected if self.detected else 0.0,
            "grasp_recall": self.detected / self.graspable if self.graspable else 0.0,
            "inst_iou": float(np.mean(self.inst_ious)) if self.inst_ious else 0.0,
            "fgbg_iou": float(fgbg.mean()),
            "top1_acc": self.top1_correct / self.images if self.images else 0.0,
            "graspable_objects": self.graspable,
            "detected_objects": self.detected,
        } | ({"mask_errors": self.breakdown.summary()} if self.breakdown is not None else {}) | (
            {"foreground_errors": self.foreground_breakdown.summary()} if self.foreground_breakdown is not None else {}) | (
            {"grasp_errors": self.grasp_breakdown.summary()} if self.grasp_breakdown is not None else {})


def format_line(summary: dict) -> str:
    return (f"eval: images={summary['images']} grasp_acc={summary['grasp_acc']:.4f} "
            f"inst_iou={summary['inst_iou']:.4f} fgbg_iou={summary['fgbg_iou']:.4f}")
