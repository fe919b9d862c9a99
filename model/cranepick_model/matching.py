"""Matching of anchors or proposals to ground-truth boxes, and balanced sampling."""

from __future__ import annotations

import torch

BELOW_LOW = -1
BETWEEN = -2


class Matcher:
    """Assigns each prediction the ground-truth box it overlaps most.

    ``match(iou)`` with ``iou`` (G, N) returns (N,) indices: the matched ground truth where the best
    IoU is at least ``high``, ``BELOW_LOW`` (-1) where it is below ``low``, ``BETWEEN`` (-2) in between.
    With ``allow_low_quality``, each ground truth also keeps the predictions that overlap it best
    (ties included) even under ``high``, so every ground truth gets at least one match.
    """

    def __init__(self, high: float, low: float, allow_low_quality: bool):
        if low > high:
            raise ValueError(f"Matcher: low threshold {low} exceeds high threshold {high}")
        self.high, self.low, self.allow_low_quality = high, low, allow_low_quality

    def __call__(self, iou: torch.Tensor) -> torch.Tensor:
        if iou.numel() == 0:
            return torch.full((iou.shape[1],), BELOW_LOW, dtype=torch.int64)
        best, matches = iou.max(dim=0)
        original = matches.clone()
        matches[best < self.low] = BELOW_LOW
        matches[(best >= self.low) & (best < self.high)] = BETWEEN
        if self.allow_low_quality:
            best_per_gt = iou.max(dim=1).values
            gt_idx, pred_idx = torch.nonzero((iou == best_per_gt[:, None]) & (best_per_gt[:, None] > 0),
                                             as_tuple=True)
            matches[pred_idx] = original[pred_idx]
        return matches


class BalancedSampler:
    """Samples at most ``batch_per_image`` predictions, at most ``positive_fraction`` of them positive.

    ``labels`` (N,): 1 positive, 0 negative, -1 ignored. Returns (positive indices, negative indices).
    """

    def __init__(self, batch_per_image: int, positive_fraction: float):
        self.batch_per_image, self.positive_fraction = batch_per_image, positive_fraction

    def __call__(self, labels: torch.Tensor, generator: torch.Generator | None = None):
        positive = torch.nonzero(labels >= 1).flatten()
        negative = torch.nonzero(labels == 0).flatten()
        num_pos = min(positive.numel(), int(self.batch_per_image * self.positive_fraction))
        num_neg = min(negative.numel(), self.batch_per_image - num_pos)
        pos = positive[torch.randperm(positive.numel(), generator=generator)[:num_pos]]
        neg = negative[torch.randperm(negative.numel(), generator=generator)[:num_neg]]
        return pos, neg


def box_iou(boxes_a: torch.Tensor, boxes_b: torch.Tensor) -> torch.Tensor:
    """IoU matrix (A, B) of boxes (x1, y1, x2, y2); widths are x2 - x1."""
    area_a = (boxes_a[:, 2] - boxes_a[:, 0]) * (boxes_a[:, 3] - boxes_a[:, 1])
    area_b = (boxes_b[:, 2] - boxes_b[:, 0]) * (boxes_b[:, 3] - boxes_b[:, 1])
    iw = (torch.min(boxes_a[:, None, 2], boxes_b[None, :, 2]) - torch.max(boxes_a[:, None, 0], boxes_b[None, :, 0]))
    ih = (torch.min(boxes_a[:, None, 3], boxes_b[None, :, 3]) - torch.max(boxes_a[:, None, 1], boxes_b[None, :, 1]))
    inter = iw.clamp_(min=0).mul_(ih.clamp_(min=0))
    return inter / (area_a[:, None] + area_b[None, :] - inter).clamp(min=1e-9)


def match_boxes(matcher: Matcher, gt_boxes: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """Matched ground-truth index per box (see :class:`Matcher`); all BELOW_LOW without ground truth."""
    if gt_boxes.numel() == 0:
        return torch.full((boxes.shape[0],), BELOW_LOW, dtype=torch.int64)
    return matcher(box_iou(gt_boxes, boxes))
