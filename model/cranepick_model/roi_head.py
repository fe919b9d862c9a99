"""The RoI head of the grasp branch: multi-scale RoIAlign, orientation classification and box deltas.

``GraspHead`` (exported as grasp_head.onnx): RoI features (N, C, S, S) -> class logits (N, 19, 1, 1)
and class-specific deltas (N, 76, 1, 1). Class 0 is "invalid", class k = 1..18 is orientation bin
k - 1 (angle 10 (k - 1) + 5 deg); deltas ``4c .. 4c + 3`` belong to class c (box weights from the
config, default 10, 10, 5, 5). The fully connected layers are convolutions (S x S, then 1 x 1) so
that OpenCV DNN runs them on N x C x 1 x 1 tensors.
"""

from __future__ import annotations


import torch
from torch import nn
from torchvision.ops import batched_nms, roi_align

from . import geometry, losses
from .box_coder import BoxCoder, clip_boxes, remove_small
from .matching import BalancedSampler, Matcher, match_boxes

NUM_CLASSES = geometry.NUM_BINS + 1
INVALID_CLASS = 0


class GraspHead(nn.Module):
    def __init__(self, in_channels: int, roi_size: int, hidden: int):
        super().__init__()
        self.fc6 = nn.Conv2d(in_channels, hidden, roi_size)
        self.fc7 = nn.Conv2d(hidden, hidden, 1)
        self.cls_score = nn.Conv2d(hidden, NUM_CLASSES, 1)
        self.bbox_pred = nn.Conv2d(hidden, 4 * NUM_CLASSES, 1)
        nn.init.normal_(self.cls_score.weight, std=0.01)
        nn.init.normal_(self.bbox_pred.weight, std=0.001)
        nn.init.constant_(self.cls_score.bias, 0)
        nn.init.constant_(self.bbox_pred.bias, 0)

    def forward(self, roi_features):
        x = torch.relu(self.fc6(roi_features))
        x = torch.relu(self.fc7(x))
        return self.cls_score(x), self.bbox_pred(x)


def roi_levels(boxes: torch.Tensor, levels, canonical_scale: float, canonical_level: int) -> torch.Tensor:
    """FPN level of each RoI: floor(k0 + log2(sqrt(area) / s0) + 1e-6) clamped to the RoI levels."""
    area = ((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])).clamp(min=1e-6)
    lvl = torch.floor(canonical_level + torch.log2(torch.sqrt(area) / canonical_scale) + 1e-6)
    return lvl.clamp(min(levels), max(levels)).to(torch.int64)


def multiscale_roi_align(features: dict, boxes_per_image, cfg_roi: dict) -> torch.Tensor:
    """RoIAlign (aligned, fixed sampling ratio) of each box on its FPN level; (N, C, S, S) in the order
    of the concatenated boxes."""
    boxes = torch.cat(boxes_per_image)
    batch_idx = torch.cat([torch.full((len(b),), i, dtype=boxes.dtype) for i, b in enumerate(boxes_per_image)])
    levels = roi_levels(boxes, cfg_roi["levels"], cfg_roi["canonical_scale"], cfg_roi["canonical_level"])
    size = cfg_roi["output_size"]
    first = features[f"p{cfg_roi['levels'][0]}"]
    out = first.new_zeros((boxes.shape[0], first.shape[1], size, size))
    for level in cfg_roi["levels"]:
        idx = torch.nonzero(levels == level).flatten()
        if idx.numel() == 0:
            continue
        rois = torch.cat([batch_idx[idx, None], boxes[idx]], dim=1)
        out[idx] = roi_align(features[f"p{level}"], rois, (size, size), spatial_scale=1.0 / 2 ** level,
                             sampling_ratio=cfg_roi["sampling_ratio"], aligned=True)
    return out


def postprocess(class_logits: torch.Tensor, deltas: torch.Tensor, proposals: torch.Tensor, image_size,
                cfg_roi: dict):
    """Grasps of one image from the head outputs for its proposals (N, 4).

    Softmax over the 19 classes; for every orientation class the proposal decoded with that class's
    deltas and clipped; candidates above ``score_threshold`` and at least ``min_size`` wide and high;
    NMS per class at ``nms_iou``; the ``detections_per_image`` best. Returns grasps (K, 5)
    (x, y, w, h, theta_deg) in input pixels and scores (K,), sorted by score.
    """
    coder = BoxCoder(cfg_roi["box_weights"])
    n = proposals.shape[0]
    height, width = image_size
    probs = torch.softmax(class_logits.reshape(n, NUM_CLASSES), dim=1)
    d = deltas.reshape(n, NUM_CLASSES, 4)
    boxes = coder.decode(d.reshape(-1, 4), proposals.repeat_interleave(NUM_CLASSES, dim=0))
    boxes = clip_boxes(boxes, height, width).reshape(n, NUM_CLASSES, 4)[:, 1:]
    scores = probs[:, 1:]
    labels = torch.arange(1, NUM_CLASSES).expand(n, -1)
    boxes, scores, labels = boxes.reshape(-1, 4), scores.reshape(-1), labels.reshape(-1)
    keep = torch.nonzero(scores > cfg_roi["score_threshold"]).flatten()
    boxes, scores, labels = boxes[keep], scores[keep], labels[keep]
    keep = remove_small(boxes, cfg_roi["min_size"])
    boxes, scores, labels = boxes[keep], scores[keep], labels[keep]
    keep = batched_nms(boxes, scores, labels, cfg_roi["nms_iou"])[: cfg_roi["detections_per_image"]]
    boxes, scores, labels = boxes[keep], scores[keep], labels[keep]
    theta = torch.as_tensor(geometry.bin_to_angle((labels - 1).numpy()), dtype=boxes.dtype)
    grasps = torch.stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2,
                          boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1], theta], dim=1)
    return grasps, scores


class RoITargets:
    """Training-time sampling of RoIs and the grasp-branch losses L_box and L_rot."""

    def __init__(self, cfg_roi: dict, smooth_l1_beta: float):
        self.cfg = cfg_roi
        self.coder = BoxCoder(cfg_roi["box_weights"])
        self.matcher = Matcher(cfg_roi["fg_iou"], cfg_roi["bg_iou"], allow_low_quality=False)
        self.sampler = BalancedSampler(cfg_roi["batch_per_image"], cfg_roi["positive_fraction"])
        self.beta = smooth_l1_beta

    @torch.no_grad()
    def sample(self, proposals, gt_boxes, gt_labels):
        """Per image: proposals plus the ground-truth boxes, matched and sampled.

        Returns lists of sampled boxes (S, 4), class labels (S,) and regression targets (S, 4)."""
        boxes_out, labels_out, targets_out = [], [], []
        for props, gt, lab in zip(proposals, gt_boxes, gt_labels):
            props = torch.cat([props, gt]) if gt.numel() else props
            matches = match_boxes(self.matcher, gt, props)
            labels = torch.where(matches >= 0, lab[matches.clamp(min=0)] if gt.numel() else matches * 0, 0)
            labels = torch.where(matches == -2, -1, labels)
            pos, neg = self.sampler(labels)
            idx = torch.cat([pos, neg])
            sampled = props[idx]
            sampled_labels = labels[idx].clone()
            targets = torch.zeros_like(sampled)
            if pos.numel():
                targets[: pos.numel()] = self.coder.encode(gt[matches[pos]], props[pos])
            boxes_out.append(sampled)
            labels_out.append(sampled_labels)
            targets_out.append(targets)
        return boxes_out, labels_out, targets_out

    def loss(self, class_logits, deltas, labels, targets):
        """(L_box, L_rot) over all sampled RoIs of the batch."""
        n = class_logits.shape[0]
        logits = class_logits.reshape(n, NUM_CLASSES)
        d = deltas.reshape(n, NUM_CLASSES, 4)
        loss_rot = losses.orientation_loss(logits, labels)
        pos = torch.nonzero(labels > 0).flatten()
        loss_box = losses.box_regression_loss(d[pos, labels[pos]], targets[pos], n, self.beta)
        return loss_box, loss_rot


def grasp_boxes_and_labels(grasps: torch.Tensor):
    """Axis-aligned boxes (G, 4) and class labels (bin + 1) of ground-truth grasps (G, 5)."""
    if grasps.numel() == 0:
        return grasps.new_zeros((0, 4)), torch.zeros((0,), dtype=torch.int64)
    g = grasps
    boxes = torch.stack([g[:, 0] - g[:, 2] / 2, g[:, 1] - g[:, 3] / 2, g[:, 0] + g[:, 2] / 2,
                         g[:, 1] + g[:, 3] / 2], dim=1)
    labels = torch.as_tensor(geometry.angle_to_bin(g[:, 4].numpy()), dtype=torch.int64) + 1
    return boxes, labels


