"""Composition root: the joint grasp-detection and segmentation network (paper §4).

``build_network(cfg)`` wires the injected parts; ``CranePickNet.trunk(image)`` is what trunk.onnx
computes, ``grasp_head`` and ``instance_head`` are the other two graphs, and ``losses(batch)`` is the
training objective of the supplement. Inference with post-processing lives in :mod:`runtime`, shared
by the PyTorch and the OpenCV DNN engines.
"""

from __future__ import annotations

import torch
from torch import nn
import torch.nn.functional as F

from . import coordconv, losses as L
from .anchors import AnchorGenerator
from .backbone import ResNetFPN
from .roi_head import GraspHead, RoITargets, multiscale_roi_align
from .rpn import RegionProposals, RPNHead, flatten_level
from .segmentation import InstanceHead, SegmentationBackbone, SemanticHead, point_descriptors

SEG_STRIDE = 4


class CranePickNet(nn.Module):
    def __init__(self, cfg: dict, *, backbone: ResNetFPN, rpn_head: RPNHead, grasp_head: GraspHead,
                 seg_backbone: SegmentationBackbone, semantic_head: SemanticHead, instance_head: InstanceHead):
        super().__init__()
        self.cfg = cfg
        self.backbone = backbone
        self.rpn_head = rpn_head
        self.grasp_head = grasp_head
        self.seg_backbone = seg_backbone
        self.semantic_head = semantic_head
        self.instance_head = instance_head
        anc = cfg["anchors"]
        self.anchor_generator = AnchorGenerator(levels=anc["levels"], sizes=anc["sizes"],
                                                aspect_ratios=anc["aspect_ratios"])
        self.region_proposals = RegionProposals(cfg["rpn"], cfg["loss"]["smooth_l1_beta"])
        self.roi_targets = RoITargets(cfg["roi"], cfg["loss"]["smooth_l1_beta"])

    @property
    def image_size(self):
        return self.cfg["input"]["height"], self.cfg["input"]["width"]

    def trunk(self, image: torch.Tensor) -> dict:
        """image (B, 3, H, W) normalised BGR -> FPN levels ``p2..p6``, RPN outputs per anchor level
        ``rpn_logits_pK`` (B, A, H/s, W/s) and ``rpn_deltas_pK`` (B, 4A, ...), ``seg_features``
        (B, Cs, H/4, W/4) and ``sem_logits`` (B, 2, H/4, W/4)."""
        feats = self.backbone(image)
        out = dict(feats)
        levels = self.cfg["anchors"]["levels"]
        for level, (logits, deltas) in zip(levels, self.rpn_head([feats[f"p{k}"] for k in levels])):
            out[f"rpn_logits_p{level}"] = logits
            out[f"rpn_deltas_p{level}"] = deltas
        seg = self.seg_backbone(feats)
        out["seg_features"] = seg
        out["sem_logits"] = self.semantic_head(seg)
        return out

    def flat_rpn(self, out: dict):
        levels = self.cfg["anchors"]["levels"]
        flat = [flatten_level(out[f"rpn_logits_p{k}"], out[f"rpn_deltas_p{k}"]) for k in levels]
        anchors = self.anchor_generator([tuple(out[f"rpn_logits_p{k}"].shape[2:]) for k in levels])
        return [f[0] for f in flat], [f[1] for f in flat], anchors

    def instance_logits(self, seg_features, depth_feat, points_xy, batch_index, thetas_rad=None):
        """Mask logits (P, 1, h, w) for point proposals (P, 2) in input pixels on images ``batch_index``;
        ``thetas_rad`` (P,) the closing directions, needed when ``instance.axis_maps`` is on."""
        ins = self.cfg["instance"]
        maps = coordconv.maps_from_config_torch(depth_feat, points_xy, batch_index, ins, SEG_STRIDE)
        if ins["axis_maps"]:
            axis = coordconv.axis_maps_torch(depth_feat.shape[1:], points_xy, thetas_rad, stride=SEG_STRIDE,
                                             radius_px=ins["radius_px"])
            maps = torch.cat([maps, axis], dim=1)
        desc = point_descriptors(seg_features, points_xy, batch_index, SEG_STRIDE)
        return self.instance_head.forward_shared(seg_features, batch_index, maps, desc)

    def losses(self, batch: dict) -> dict:
        """The loss terms and their weighted ``total`` for a collated training batch (see data.collate)."""
        cfg_loss = self.cfg["loss"]
        height, width = batch["image"].shape[2:]
        out = self.trunk(batch["image"])
        flat_logits, flat_deltas, anchors = self.flat_rpn(out)
        rpn_obj, rpn_box = self.region_proposals.loss(flat_logits, flat_deltas, anchors, batch["gt_boxes"])
        proposals = self.region_proposals.proposals(flat_logits, flat_deltas, anchors, (height, width), True)
        rois, labels, targets = self.roi_targets.sample([p[0] for p in proposals], batch["gt_boxes"],
                                                        batch["gt_labels"])
        feats = {k: v for k, v in out.items() if k.startswith("p")}
        cls_logits, deltas = self.grasp_head(multiscale_roi_align(feats, rois, self.cfg["roi"]))
        box, rot = self.roi_targets.loss(cls_logits, deltas, torch.cat(labels), torch.cat(targets))
        sem_logits = F.interpolate(out["sem_logits"], size=(height, width), mode="bilinear", align_corners=False)
        sem = L.hard_pixel_semantic_loss(sem_logits, batch["semantic"], cfg_loss["sem_hard_fraction"])
        depth_feat = coordconv.feature_depth_torch(batch["depth"], SEG_STRIDE, self.cfg["instance"]["depth_min_m"],
                                                   self.cfg["instance"]["depth_max_m"])
        if batch["points"].shape[0]:
            mask_logits = self.instance_logits(out["seg_features"], depth_feat, batch["points"], batch["point_batch"],
                                               batch["point_thetas"])
            mask_logits = F.interpolate(mask_logits, size=(height, width), mode="bilinear", align_corners=False)
            inst = L.normalized_focal_loss(mask_logits[:, 0], batch["point_masks"], cfg_loss["focal_gamma"])
        else:
            inst = out["seg_features"].sum() * 0.0
        grasp = rpn_obj + rpn_box + box + rot
        total = cfg_loss["lambda_grasp"] * grasp + cfg_loss["lambda_sem"] * sem + cfg_loss["lambda_inst"] * inst
        return {"total": total, "rpn_obj": rpn_obj, "rpn_box": rpn_box, "box": box, "rot": rot,
                "sem": sem, "inst": inst}


def build_network(cfg: dict) -> CranePickNet:
    bb, seg, ins = cfg["backbone"], cfg["segmentation"], cfg["instance"]
    backbone = ResNetFPN(depth=bb["depth"], base_width=bb["base_width"], fpn_channels=bb["fpn_channels"],
                         frozen_stages=bb["frozen_stages"])
    num_anchors = len(cfg["anchors"]["sizes"][0]) * len(cfg["anchors"]["aspect_ratios"])
    rpn_head = RPNHead(backbone.out_channels, cfg["rpn"]["conv_channels"], num_anchors)
    grasp_head = GraspHead(backbone.out_channels, cfg["roi"]["output_size"], cfg["roi"]["hidden_channels"])
    seg_backbone = SegmentationBackbone(backbone.out_channels, seg["channels_per_level"], seg["levels"],
                                        seg["dilation"])
    semantic_head = SemanticHead(seg_backbone.out_channels)
    instance_head = InstanceHead(seg_backbone.out_channels, coordconv.instance_channels(ins),
                                 ins["reduce_channels"], ins["channels"], ins["descriptor_channels"],
                                 dilations=ins["dilations"], post_dilation=ins["post_dilation"],
                                 adain_eps=ins["adain_eps"])
    return CranePickNet(cfg, backbone=backbone, rpn_head=rpn_head, grasp_head=grasp_head,
                        seg_backbone=seg_backbone, semantic_head=semantic_head, instance_head=instance_head)
