"""Reference inference: the pre- and post-processing the C++ runtime implements, around three graphs.

``Pipeline(manifest, engine)`` runs trunk -> RPN proposals -> multi-scale RoIAlign -> grasp head ->
per-class NMS -> depth-aware CoordConv at each grasp centre -> instance head, with every setting
read from the manifest. Engines: :class:`OpenCVEngine` (the exported ONNX graphs in cv2.dnn, the C++
runtime's parity target) and :class:`TorchEngine` (the trained PyTorch modules). An engine's
``instance_context(seg_features)`` is what the masks of a frame share (computed once per frame) and
``instance_head(context, coord_maps, descriptor)`` one mask's logits.
"""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import torch

from . import coordconv, data, refine, rerank
from .anchors import AnchorGenerator
from .graphs import GraspHeadGraph, InstanceHeadGraph, TrunkGraph
from .roi_head import multiscale_roi_align, postprocess
from .rpn import RegionProposals, flatten_level


def read_graph(weights_dir: str, file: str):
    """A graph file of a weights folder in OpenCV DNN on the CPU; FileNotFoundError naming it."""
    path = os.path.join(weights_dir, file)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: graph file named in manifest.json is missing")
    net = cv2.dnn.readNetFromONNX(path)
    net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
    net.setPreferableTarget(cv2.dnn.DNN_TARGET_CPU)
    return net


class OnnxRefiner:
    """:class:`refine.TorchRefiner`'s twin over a weights folder's two exported graphs (the
    manifest's ``refiner`` section, written by ``refine_export --into``) in OpenCV DNN: what the C++
    runtime runs, and so what ``infer``, ``evaluate`` and the parity test see for shipped weights."""

    def __init__(self, weights_dir: str, section: dict):
        self.cfg = {k: section[k] for k in ("band_px", "depth_min_m", "depth_max_m", "radius_px")}
        self.max_abs_logit = float(section.get("max_abs_logit", 0.0))
        keys = ("features", "points") + (("foreground",) if "foreground" in section else ())
        self.nets = {key: read_graph(weights_dir, section[key]["file"]) for key in keys}
        if "foreground" in section:
            self.cfg["fg_max_abs_logit"] = float(section["foreground"]["max_abs_logit"])

    @property
    def has_foreground(self) -> bool:
        return "foreground" in self.nets

    def frame(self, image_blob: np.ndarray, depth_input_m: np.ndarray, seg_features: np.ndarray):
        d = refine.depth_channels(depth_input_m, self.cfg["depth_min_m"], self.cfg["depth_max_m"])[None]
        net = self.nets["features"]
        net.setInput(np.ascontiguousarray(image_blob, np.float32), "image")
        net.setInput(np.ascontiguousarray(d, np.float32), "depth")
        net.setInput(np.ascontiguousarray(seg_features, np.float32), "seg_features")
        fine, context = net.forward(["fine", "context"])
        return torch.from_numpy(fine[0].copy()), torch.from_numpy(context[0].copy())

    def mask(self, state, logits: np.ndarray, grasp: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        def correction(x):
            net = self.nets["points"]
            net.setInput(np.ascontiguousarray(x.numpy().T[None, :, :, None]), "point_features")
            return net.forward("logit_delta")[0, 0, :, 0]

        return refine.refined_mask(state, logits, grasp, bgr, depth_m, self.cfg, self.max_abs_logit, correction)

    def foreground(self, state, coarse_fg_camera: np.ndarray, bgr: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        def correction(x):
            net = self.nets["foreground"]
            net.setInput(np.ascontiguousarray(x.numpy().T[None, :, :, None]), "point_features")
            return net.forward("logit_delta")[0, 0, :, 0]

        return refine.refined_foreground(state, coarse_fg_camera, bgr, depth_m, self.cfg, correction)


class TorchEngine:
    """The graphs as PyTorch modules of a CranePickNet (in eval mode); the instance head is the
    trained module as it is (its context is the segmentation features themselves)."""

    def __init__(self, net):
        self.net = net.eval()
        self.names = TrunkGraph.output_names(net.cfg)
        self._trunk, self._grasp, self._inst = TrunkGraph(net), GraspHeadGraph(net), InstanceHeadGraph(net)

    @torch.no_grad()
    def trunk(self, image: np.ndarray) -> dict:
        return {n: o.numpy() for n, o in zip(self.names, self._trunk(torch.from_numpy(image)))}

    @torch.no_grad()
    def grasp_head(self, roi_features: np.ndarray):
        cls, deltas = self._grasp(torch.from_numpy(roi_features))
        return cls.numpy(), deltas.numpy()

    def instance_context(self, seg_features: np.ndarray) -> np.ndarray:
        return seg_features

    @torch.no_grad()
    def instance_head(self, context, coord_maps, descriptor) -> np.ndarray:
        return self._inst(torch.from_numpy(context), torch.from_numpy(coord_maps),
                          torch.from_numpy(descriptor)).numpy()


class OpenCVEngine:
    """The exported graphs of a weights folder, run by OpenCV DNN (CPU backend). When the manifest has
    the instance head split (``instance_shared`` and ``instance_tail``), the shared graph runs once per
    frame and the tail once per mask; otherwise ``instance_head`` runs whole for every mask."""

    def __init__(self, weights_dir: str, manifest: dict):
        graphs = manifest["graphs"]
        self.split = "instance_shared" in graphs and "instance_tail" in graphs
        instance = ("instance_shared", "instance_tail") if self.split else ("instance_head",)
        self.nets = {key: read_graph(weights_dir, graphs[key]["file"]) for key in ("trunk", "grasp_head") + instance}
        self.trunk_names = graphs["trunk"]["outputs"]
        self.cv_threads_set = False
        # The mask refiner at camera resolution, where the folder ships one (refine.py).
        self.refiner = OnnxRefiner(weights_dir, manifest["refiner"]) if "refiner" in manifest else None

    def trunk(self, image: np.ndarray) -> dict:
        net = self.nets["trunk"]
        net.setInput(np.ascontiguousarray(image, np.float32), "image")
        return dict(zip(self.trunk_names, net.forward(self.trunk_names)))

    def grasp_head(self, roi_features: np.ndarray):
        net = self.nets["grasp_head"]
        net.setInput(np.ascontiguousarray(roi_features, np.float32), "roi_features")
        cls, deltas = net.forward(["class_logits", "box_deltas"])
        return cls, deltas

    def instance_context(self, seg_features: np.ndarray) -> np.ndarray:
        if not self.split:
            return seg_features
        net = self.nets["instance_shared"]
        net.setInput(np.ascontiguousarray(seg_features, np.float32), "seg_features")
        return net.forward("instance_shared").copy()

    def instance_head(self, context, coord_maps, descriptor) -> np.ndarray:
        if self.split:
            net = self.nets["instance_tail"]
            net.setInput(np.ascontiguousarray(context, np.float32), "instance_shared")
        else:
            net = self.nets["instance_head"]
            net.setInput(np.ascontiguousarray(context, np.float32), "seg_features")
        if coord_maps.shape[1]:
            net.setInput(np.ascontiguousarray(coord_maps, np.float32), "coord_maps")
        net.setInput(np.ascontiguousarray(descriptor, np.float32), "descriptor")
        return net.forward("mask_logits")


def load_manifest(weights_dir: str) -> dict:
    path = os.path.join(weights_dir, "manifest.json")
    try:
        with open(path, encoding="utf-8") as f:
            manifest = json.load(f)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no manifest.json in the weights folder") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from None
    if manifest.get("format") != "cranepick-model/1":
        raise ValueError(f"{path}: unknown manifest format {manifest.get('format')!r}")
    return manifest


def network_input(input_cfg: dict, bgr: np.ndarray, depth_m: np.ndarray):
    """A camera frame as the trunk takes it: the (1, 3, H, W) normalised image blob and the depth
    (H, W) metres at input size (nearest, so no depth is invented at edges); ``input_cfg`` is the
    manifest's ``input`` section."""
    h, w = input_cfg["height"], input_cfg["width"]
    image = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_LINEAR)
    depth = cv2.resize(depth_m.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST)
    return data.normalise_image(image, input_cfg["mean"], input_cfg["std"])[None], depth


def refine_camera_input(input_cfg: dict, bgr: np.ndarray, depth_m: np.ndarray):
    """A refiner's ``fine`` input at camera resolution (refine.FINE_INPUTS "camera"): the camera image
    normalised as the network's input is, and the depth as it came."""
    return data.normalise_image(bgr, input_cfg["mean"], input_cfg["std"])[None], depth_m.astype(np.float32)


class Pipeline:
    def __init__(self, manifest: dict, engine, refiner=None):
        self.m = manifest
        self.engine = engine
        # refine.TorchRefiner / OnnxRefiner, or None: the coarse masks as they are. By default the
        # engine's (an OpenCVEngine of a folder that ships a refiner).
        self.refiner = refiner if refiner is not None else getattr(engine, "refiner", None)
        # The manifest's grasp re-ranking (rerank.py), or None: the grasp head's order and scores.
        self.rerank = manifest.get("rerank")
        inp = manifest["input"]
        self.size = (inp["height"], inp["width"])
        anc = manifest["anchors"]
        self.anchor_generator = AnchorGenerator(levels=anc["levels"], sizes=anc["sizes"],
                                                aspect_ratios=anc["aspect_ratios"])
        rpn = manifest["rpn"]
        self.rpn = RegionProposals({"pre_nms_top_n_test": rpn["pre_nms_top_n"], "post_nms_top_n_test": rpn["post_nms_top_n"],
                                    "nms_iou": rpn["nms_iou"], "min_size": rpn["min_size"], "fg_iou": 0.7,
                                    "bg_iou": 0.3, "batch_per_image": 1, "positive_fraction": 0.5}, 1.0)
        self.roi = manifest["roi"]
        cc = manifest["instance"]["coordconv"]
        self.instance_cfg = {"coordconv": cc["variant"], "radius_px": cc["radius_px"], "alpha": cc["alpha"],
                             "beta": cc["beta"], "depth_min_m": cc["depth_min_m"], "depth_max_m": cc["depth_max_m"],
                             "focal_px": cc["focal_px"]}
        self.stride = cc["stride"]
        self.axis_maps = bool(manifest["instance"].get("axis_maps", {}).get("enabled", False))
        self.max_masks = manifest["instance"]["max_masks_per_image"]
        self.mask_threshold = manifest["instance"]["mask_threshold_logit"]

    def preprocess(self, bgr: np.ndarray, depth_m: np.ndarray):
        return network_input(self.m["input"], bgr, depth_m)

    def __call__(self, bgr: np.ndarray, depth_m: np.ndarray, *, with_masks: bool = True,
                 keep_logits: bool = False) -> dict:
        """Detections on one camera frame (BGR uint8, depth metres) in camera pixels: ``grasps`` (K, 5),
        ``scores`` (K,), ``masks`` (M, H0, W0) bool for the first M = min(K, max_masks) grasps,
        ``foreground`` (H0, W0) bool (refined where the refiner has a foreground head); with
        ``keep_logits`` also the instance head's coarse ``mask_logits`` (M, h, w), the trunk's
        ``seg_features`` and the coarse foreground logits ``fg_logits`` (h, w) = sem[1] - sem[0]."""
        h0, w0 = bgr.shape[:2]
        h, w = self.size
        blob, depth = self.preprocess(bgr, depth_m)
        out = self.engine.trunk(blob)
        levels = self.m["anchors"]["levels"]
        flat = [flatten_level(torch.from_numpy(out[f"rpn_logits_p{k}"]), torch.from_numpy(out[f"rpn_deltas_p{k}"]))
                for k in levels]
        anchors = self.anchor_generator([out[f"rpn_logits_p{k}"].shape[2:] for k in levels])
        boxes, _ = self.rpn.proposals([f[0] for f in flat], [f[1] for f in flat], anchors, (h, w), False)[0]
        feats = {f"p{k}": torch.from_numpy(out[f"p{k}"]) for k in self.roi["levels"]}
        if boxes.shape[0]:
            rois = multiscale_roi_align(feats, [boxes], self.roi).numpy()
            cls, deltas = self.engine.grasp_head(rois)
            grasps, scores = postprocess(torch.from_numpy(cls), torch.from_numpy(deltas), boxes, (h, w), self.roi)
            grasps, scores = grasps.numpy(), scores.numpy()
        else:
            grasps, scores = np.zeros((0, 5), np.float32), np.zeros((0,), np.float32)
        sem = out["sem_logits"][0]
        fg_logits = sem[1] - sem[0]
        coarse_fg = cv2.resize(fg_logits, (w0, h0), interpolation=cv2.INTER_LINEAR)
        refiner = self.refiner
        refine_fg = refiner is not None and refiner.has_foreground
        refine_state = None
        if refiner is not None and (refine_fg or (with_masks and len(grasps))):
            rblob, rdepth = blob, depth
            if refiner.cfg.get("fine_input", "network") == "camera":
                rblob, rdepth = refine_camera_input(self.m["input"], bgr, depth_m)
            refine_state = refiner.frame(rblob, rdepth, out["seg_features"])
        if refine_fg:
            foreground = refiner.foreground(refine_state, coarse_fg, bgr, depth_m)
        else:
            foreground = coarse_fg > 0
        to_camera = np.linalg.inv(np.vstack([data.input_affine((h0, w0), (h, w)), [0, 0, 1]]))[:2]
        camera_grasps = data.transform_grasps(grasps, to_camera)
        if self.rerank is not None and len(grasps):
            # the candidates in the order of the room beside their jaws (rerank.py); that is their score
            new = rerank.scores_of(self.rerank, camera_grasps, scores, depth_m)
            order = np.argsort(-new, kind="stable")
            grasps, camera_grasps, scores = grasps[order], camera_grasps[order], new[order]
        masks = np.zeros((0, h0, w0), bool)
        kept = []
        if with_masks and len(grasps):
            seg = out["seg_features"]
            depth_feat = coordconv.feature_depth(depth, self.stride, self.instance_cfg["depth_min_m"],
                                                 self.instance_cfg["depth_max_m"])
            _, _, fh, fw = seg.shape
            masks = np.zeros((min(len(grasps), self.max_masks), h0, w0), bool)
            context = self.engine.instance_context(seg)
            for i in range(len(masks)):
                p = grasps[i, :2]
                maps = coordconv.maps_from_config(depth_feat, p, self.instance_cfg, self.stride)
                if self.axis_maps:
                    axis = coordconv.axis_maps(maps.shape[1:], p,
                                               np.deg2rad(float(grasps[i, 4])), stride=self.stride,
                                               radius_px=self.instance_cfg["radius_px"])
                    maps = np.concatenate([maps, axis])
                maps = maps[None]
                row = min(max(int(np.floor(p[1] / self.stride)), 0), fh - 1)
                col = min(max(int(np.floor(p[0] / self.stride)), 0), fw - 1)
                desc = np.ascontiguousarray(seg[:, :, row, col][:, :, None, None])
                logits = self.engine.instance_head(context, maps, desc)[0, 0]
                if keep_logits:
                    kept.append(logits.copy())
                if refine_state is not None:
                    masks[i] = self.refiner.mask(refine_state, logits, camera_grasps[i], bgr, depth_m)
                else:
                    masks[i] = cv2.resize(logits, (w0, h0), interpolation=cv2.INTER_LINEAR) > self.mask_threshold
        result = {"grasps": camera_grasps, "scores": scores.astype(np.float32), "masks": masks,
                  "foreground": foreground}
        if keep_logits:
            result.update(mask_logits=np.asarray(kept, np.float32).reshape(len(kept), *out["seg_features"].shape[2:]),
                          seg_features=out["seg_features"], fg_logits=fg_logits)
        return result
