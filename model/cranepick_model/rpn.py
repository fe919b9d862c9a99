"""Region proposal network over the FPN levels (Faster R-CNN / FPN), with grasp-shaped anchors.

``RPNHead`` maps each level (B, C, H, W) to objectness logits (B, A, H, W) and deltas (B, 4A, H, W)
(channel ``4a + k`` holds coordinate k of anchor a). :func:`flatten_level` orders both as the anchors
are ordered, (row, column, anchor). :class:`RegionProposals` decodes, filters and NMSes them and, in
training, computes the RPN losses.
"""

from __future__ import annotations

import torch
from torch import nn
from torchvision.ops import nms

from . import losses
from .box_coder import BoxCoder, clip_boxes, remove_small
from .matching import BalancedSampler, Matcher, match_boxes


class RPNHead(nn.Module):
    def __init__(self, in_channels: int, conv_channels: int, num_anchors: int):
        super().__init__()
        self.conv = nn.Conv2d(in_channels, conv_channels, 3, padding=1)
        self.cls_logits = nn.Conv2d(conv_channels, num_anchors, 1)
        self.bbox_pred = nn.Conv2d(conv_channels, 4 * num_anchors, 1)
        for layer in (self.conv, self.cls_logits, self.bbox_pred):
            nn.init.normal_(layer.weight, std=0.01)
            nn.init.constant_(layer.bias, 0)

    def forward(self, features):
        out = []
        for f in features:
            t = torch.relu(self.conv(f))
            out.append((self.cls_logits(t), self.bbox_pred(t)))
        return out


def flatten_level(logits: torch.Tensor, deltas: torch.Tensor):
    """(B, A, H, W), (B, 4A, H, W) -> (B, H*W*A), (B, H*W*A, 4)."""
    b, a, h, w = logits.shape
    return (logits.permute(0, 2, 3, 1).reshape(b, -1),
            deltas.view(b, a, 4, h, w).permute(0, 3, 4, 1, 2).reshape(b, -1, 4))


class RegionProposals:
    """Proposal selection and RPN losses (no parameters).

    Per level: the ``pre_nms_top_n`` highest logits, decoded (box weights 1, 1, 1, 1), clipped to the
    image, boxes smaller than ``min_size`` dropped, NMS at ``nms_iou``; then all levels merged and the
    ``post_nms_top_n`` highest scores (sigmoid) kept.
    """

    def __init__(self, cfg_rpn: dict, smooth_l1_beta: float):
        self.cfg = cfg_rpn
        self.coder = BoxCoder((1.0, 1.0, 1.0, 1.0))
        self.matcher = Matcher(cfg_rpn["fg_iou"], cfg_rpn["bg_iou"], allow_low_quality=True)
        self.sampler = BalancedSampler(cfg_rpn["batch_per_image"], cfg_rpn["positive_fraction"])
        self.beta = smooth_l1_beta

    @torch.no_grad()
    def proposals(self, flat_logits, flat_deltas, anchors, image_size, training: bool):
        """Lists per image of (boxes (K, 4), scores (K,)). ``flat_*``: per level, from flatten_level."""
        pre_n = self.cfg["pre_nms_top_n_train" if training else "pre_nms_top_n_test"]
        post_n = self.cfg["post_nms_top_n_train" if training else "post_nms_top_n_test"]
        height, width = image_size
        result = []
        for b in range(flat_logits[0].shape[0]):
            boxes_all, scores_all = [], []
            for logits, deltas, anc in zip(flat_logits, flat_deltas, anchors):
                lg = logits[b].detach()
                k = min(pre_n, lg.numel())
                top = lg.topk(k).indices
                boxes = clip_boxes(self.coder.decode(deltas[b, top].detach(), anc[top]), height, width)
                scores = torch.sigmoid(lg[top])
                keep = remove_small(boxes, self.cfg["min_size"])
                boxes, scores = boxes[keep], scores[keep]
                keep = nms(boxes, scores, self.cfg["nms_iou"])
                boxes_all.append(boxes[keep])
                scores_all.append(scores[keep])
            boxes, scores = torch.cat(boxes_all), torch.cat(scores_all)
            order = scores.argsort(descending=True)[:post_n]
            result.append((boxes[order], scores[order]))
        return result

    def loss(self, flat_logits, flat_deltas, anchors, gt_boxes):
        """(objectness loss, box loss) averaged over the batch; ``gt_boxes``: list of (G, 4) per image."""
        logits = torch.cat(flat_logits, dim=1)
        deltas = torch.cat(flat_deltas, dim=1)
        anc = torch.cat(anchors)
        obj_losses, box_losses = [], []
        for b, gt in enumerate(gt_boxes):
            matches = match_boxes(self.matcher, gt, anc)
            labels = torch.where(matches >= 0, 1, torch.where(matches == -1, 0, -1))
            pos, neg = self.sampler(labels)
            sampled = torch.cat([pos, neg])
            obj_losses.append(losses.rpn_objectness_loss(logits[b, sampled], labels[sampled]))
            if pos.numel():
                targets = self.coder.encode(gt[matches[pos]], anc[pos])
                box_losses.append(losses.box_regression_loss(deltas[b, pos], targets, sampled.numel(), self.beta))
            else:
                box_losses.append(deltas.sum() * 0.0)
        return torch.stack(obj_losses).mean(), torch.stack(box_losses).mean()
