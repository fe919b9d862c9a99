"""manifest.json: every number the C++ runtime (and the Python reference pipeline) needs.

The reference pipeline (:mod:`runtime`) reads its settings from this structure only, never from the
training config, so anything it needs and the manifest lacks shows up in the Python tests first.
"""

from __future__ import annotations


from . import coordconv, geometry
from .anchors import cell_anchors
from .box_coder import DELTA_CLAMP
from .network import SEG_STRIDE
from .roi_head import INVALID_CLASS, NUM_CLASSES

FORMAT = "cranepick-model/1"


def trunk_output_names(cfg: dict) -> list[str]:
    names = [f"p{k}" for k in cfg["roi"]["levels"]]
    for k in cfg["anchors"]["levels"]:
        names += [f"rpn_logits_p{k}", f"rpn_deltas_p{k}"]
    return names + ["seg_features", "sem_logits"]


def build_manifest(cfg: dict, *, training: dict | None = None, metrics: dict | None = None,
                   parity: dict | None = None) -> dict:
    inp, anc, rpn, roi, ins = cfg["input"], cfg["anchors"], cfg["rpn"], cfg["roi"], cfg["instance"]
    h, w = inp["height"], inp["width"]
    seg_channels = cfg["segmentation"]["channels_per_level"] * len(cfg["segmentation"]["levels"])
    fpn = cfg["backbone"]["fpn_channels"]
    fh, fw = h // SEG_STRIDE, w // SEG_STRIDE
    coord_shape = [1, coordconv.instance_channels(ins), fh, fw]
    shared_shape = [1, ins["channels"], fh, fw]
    return {
        "format": FORMAT,
        "name": cfg["name"],
        "input": {
            "width": w, "height": h, "channel_order": "BGR", "layout": "NCHW",
            "resize": "cv2.resize INTER_LINEAR from the camera image to width x height",
            "normalisation": "x = (pixel / 255 - mean[c]) / std[c], channels B, G, R",
            "mean": list(inp["mean_bgr"]), "std": list(inp["std_bgr"]),
            "depth_resize": "cv2.resize INTER_NEAREST of depth in metres (NaN invalid) to width x height",
        },
        "graphs": {
            "trunk": {"file": "trunk.onnx", "inputs": {"image": [1, 3, h, w]},
                      "outputs": trunk_output_names(cfg)},
            "grasp_head": {"file": "grasp_head.onnx",
                           "inputs": {"roi_features": [-1, fpn, roi["output_size"], roi["output_size"]]},
                           "outputs": ["class_logits", "box_deltas"],
                           "output_shapes": {"class_logits": [-1, NUM_CLASSES, 1, 1],
                                             "box_deltas": [-1, 4 * NUM_CLASSES, 1, 1]}},
            "instance_head": {"file": "instance_head.onnx", "batch": 1,
                              "inputs": {"seg_features": [1, seg_channels, fh, fw], "coord_maps": coord_shape,
                                         "descriptor": [1, seg_channels, 1, 1]},
                              "outputs": ["mask_logits"]},
            # The same head in two graphs (runtime readers that know them use these instead of
            # instance_head): instance_shared once per frame, instance_tail once per mask.
            "instance_shared": {"file": "instance_shared.onnx",
                                "inputs": {"seg_features": [1, seg_channels, fh, fw]},
                                "outputs": ["instance_shared"],
                                "output_shapes": {"instance_shared": shared_shape},
                                "definition": "InstanceHead.shared_features: the first 3x3 conv of the 1x1 reduction "
                                              "(bias included) of seg_features alone, before its ReLU"},
            "instance_tail": {"file": "instance_tail.onnx", "batch": 1,
                              "inputs": {"instance_shared": shared_shape, "coord_maps": coord_shape,
                                         "descriptor": [1, seg_channels, 1, 1]},
                              "outputs": ["mask_logits"],
                              "definition": "InstanceHead.forward_from_shared: instance_shared plus the CoordConv maps "
                                            "through the composed reduction and first conv, then the rest of the head"},
        },
        "fpn": {"channels": fpn, "levels": [2, 3, 4, 5, 6], "strides": [4, 8, 16, 32, 64]},
        "anchors": {
            "levels": list(anc["levels"]), "strides": [2 ** k for k in anc["levels"]],
            "sizes": [list(s) for s in anc["sizes"]], "aspect_ratios": list(anc["aspect_ratios"]),
            "aspect_ratio_definition": "height / width",
            "cell_anchors": {f"p{k}": cell_anchors(s, anc["aspect_ratios"]).tolist()
                             for k, s in zip(anc["levels"], anc["sizes"])},
            "order": "per level: row, column, anchor; anchor a at cell (i, j) = cell_anchors[a] + (j*stride, i*stride, j*stride, i*stride)",
            "rpn_output_layout": "logits (1, A, H, W); deltas (1, 4A, H, W) with channel 4a + k",
        },
        "rpn": {
            "box_weights": [1.0, 1.0, 1.0, 1.0], "delta_clamp": DELTA_CLAMP,
            "pre_nms_top_n": rpn["pre_nms_top_n_test"], "post_nms_top_n": rpn["post_nms_top_n_test"],
            "nms_iou": rpn["nms_iou"], "min_size": rpn["min_size"], "score": "sigmoid(logit)",
            "procedure": "per level: top pre_nms_top_n logits, decode, clip to image, drop boxes with w or h < min_size, NMS; merge levels, keep post_nms_top_n highest scores",
        },
        "roi": {
            "levels": list(roi["levels"]), "output_size": roi["output_size"], "sampling_ratio": roi["sampling_ratio"],
            "aligned": True, "canonical_scale": roi["canonical_scale"], "canonical_level": roi["canonical_level"],
            "level_rule": "floor(canonical_level + log2(sqrt(w*h) / canonical_scale) + 1e-6) clamped to levels",
            "box_weights": list(roi["box_weights"]), "delta_clamp": DELTA_CLAMP,
            "num_classes": NUM_CLASSES, "invalid_class": INVALID_CLASS,
            "score_threshold": roi["score_threshold"], "nms_iou": roi["nms_iou"],
            "detections_per_image": roi["detections_per_image"], "min_size": roi["min_size"],
            "procedure": "softmax over classes; per orientation class c >= 1 decode with deltas 4c..4c+3, clip; keep score > score_threshold and w, h >= min_size; NMS per class; best detections_per_image",
        },
        "angles": {"num_bins": geometry.NUM_BINS, "bin_deg": geometry.BIN_DEG,
                   "class_to_theta_deg": "theta = bin_deg * (class - 1) + bin_deg / 2",
                   "convention": "closing direction from image +x, counter-clockwise on screen, [0, 180)"},
        "grasp_from_box": "x = (x1 + x2) / 2, y = (y1 + y2) / 2, w = x2 - x1 (opening width), h = y2 - y1 (jaw width)",
        "segmentation": {"stride": SEG_STRIDE, "channels": seg_channels, "semantic_classes": ["background", "foreground"],
                         "foreground_rule": "cv2.resize(sem_logits[1] - sem_logits[0], camera size, INTER_LINEAR) > 0"},
        "instance": {
            "coordconv": {"variant": ins["coordconv"], "channels": coordconv.num_channels(ins["coordconv"]),
                          "radius_px": ins["radius_px"], "alpha": ins["alpha"], "beta": ins["beta"],
                          "depth_min_m": ins["depth_min_m"], "depth_max_m": ins["depth_max_m"],
                          "focal_px": ins["focal_px"], "stride": SEG_STRIDE,
                          "definition": "DESIGN.md section 3 and cranepick_model/coordconv.py; vectors in tests/data/coordconv_vectors.json"},
            "axis_maps": {"enabled": bool(ins["axis_maps"]), "channels": coordconv.AXIS_CHANNELS if ins["axis_maps"] else 0,
                          "radius_px": ins["radius_px"], "stride": SEG_STRIDE,
                          "order": "after the CoordConv maps in coord_maps: A_across, A_along",
                          "definition": "|dx cos t - dy sin t| / R and |dx sin t + dy cos t| / R clamped to [0, 1], "
                                        "t the grasp's closing direction (bin centre, rad), dx, dy from the grasp centre "
                                        "to the cell centre in input pixels; cranepick_model/coordconv.py axis_maps"},
            "point": "centre of each detected grasp, in input pixels",
            "descriptor": "seg_features[:, :, floor(y / stride), floor(x / stride)] (clamped) as (1, C, 1, 1)",
            "mask_rule": "cv2.resize(mask_logits[0, 0], camera size, INTER_LINEAR) > mask_threshold_logit",
            "mask_threshold_logit": 0.0,
            "max_masks_per_image": ins["max_masks_per_image"],
        },
        "training": training or {},
        "metrics": metrics or {},
        "parity": parity or {},
        "config": cfg,
    }


