"""The loss terms of the supplement, each a plain function that is tested against a hand-computed case.

L = lambda_grasp (L_rpn_obj + L_rpn_box + L_box + L_rot) + lambda_sem L_sem + lambda_inst L_inst
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def smooth_l1(diff: torch.Tensor, beta: float) -> torch.Tensor:
    """Elementwise smooth-L1 (Huber) of ``diff``: 0.5 d^2 / beta where |d| < beta, |d| - 0.5 beta otherwise."""
    ad = diff.abs()
    if beta <= 0:
        return ad
    return torch.where(ad < beta, 0.5 * ad ** 2 / beta, ad - 0.5 * beta)


def rpn_objectness_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy over the sampled anchors: ``logits`` (S,), ``labels`` (S,) in {0, 1}."""
    if logits.numel() == 0:
        return logits.sum() * 0.0
    return F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))


def box_regression_loss(deltas: torch.Tensor, targets: torch.Tensor, num_sampled: int, beta: float) -> torch.Tensor:
    """Sum of smooth-L1 over the (x, y, w, h) deltas of the positives (P, 4), divided by the number of
    sampled anchors or RoIs (positives and negatives), as in Faster R-CNN."""
    if deltas.numel() == 0:
        return deltas.sum() * 0.0
    return smooth_l1(deltas - targets, beta).sum() / max(num_sampled, 1)


def orientation_loss(class_logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """L_rot: cross-entropy over 18 orientation bins plus the invalid class (index 0), averaged over all
    sampled RoIs R = R+ u R- (positives are labelled with their bin + 1, negatives with 0)."""
    if class_logits.numel() == 0:
        return class_logits.sum() * 0.0
    return F.cross_entropy(class_logits, labels)


def hard_pixel_semantic_loss(logits: torch.Tensor, target: torch.Tensor, hard_fraction: float = 0.25) -> torch.Tensor:
    """L_sem: per-pixel log loss on the ``hard_fraction`` of pixels with the lowest probability of their
    true class (weights 1/(fraction W H) on them, 0 elsewhere), per image, averaged over the batch.

    ``logits`` (B, C, H, W), ``target`` (B, H, W) int64 class indices."""
    per_pixel = F.cross_entropy(logits, target, reduction="none").flatten(1)
    k = max(1, int(round(hard_fraction * per_pixel.shape[1])))
    return per_pixel.topk(k, dim=1).values.mean()


def normalized_focal_loss(logits: torch.Tensor, target: torch.Tensor, gamma: float = 2.0, eps: float = 1e-8) -> torch.Tensor:
    """L_inst: normalised focal loss (AdaptIS) of binary mask logits (P, H, W) against targets (P, H, W)
    in {0, 1}: ``-(1/sum w) sum w log q`` with q the probability of the correct label and
    ``w = (1 - q)^gamma``; the normaliser ``sum w`` is held constant in the gradient (as AdaptIS does).
    Averaged over the P masks."""
    t = target.to(logits.dtype)
    log_p = F.logsigmoid(logits)
    log_not_p = F.logsigmoid(-logits)
    log_q = t * log_p + (1 - t) * log_not_p
    q = torch.exp(log_q)
    w = (1 - q).clamp(min=0) ** gamma
    norm = w.flatten(1).sum(dim=1).detach() + eps
    return (-(w * log_q).flatten(1).sum(dim=1) / norm).mean()
