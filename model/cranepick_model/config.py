"""YAML configuration of the network, its training and its evaluation.

A config file overrides the defaults below key by key. Every key is validated on load; an error
(:class:`ConfigError`) names the file, the dotted key and what was wrong, as DESIGN.md §3 asks.
"""

from __future__ import annotations

import copy
import math
import os
from typing import Any

import yaml

COORDCONV_VARIANTS = ("none", "rel", "rel+ddist", "rel+ddist+f25d", "rel+dsim", "rel+hha")
BACKBONE_DEPTHS = (18, 34, 50, 101)

# The network's parts as CranePickNet names them (train.trainable picks among them).
NETWORK_PARTS = ("backbone", "rpn_head", "grasp_head", "seg_backbone", "semantic_head", "instance_head")

# The defaults are the shipped "default" model (see docs/model.md for why each value).
DEFAULTS: dict[str, Any] = {
    "name": "default",
    "seed": 1,
    "input": {
        "width": 384,
        "height": 288,
        # Normalisation of the BGR image: x = (pixel / 255 - mean) / std, channel order B, G, R.
        "mean_bgr": [0.406, 0.456, 0.485],
        "std_bgr": [0.225, 0.224, 0.229],
    },
    "backbone": {
        "depth": 18,
        "base_width": 32,
        "fpn_channels": 64,
        "frozen_stages": 0,
    },
    "anchors": {
        # FPN levels the RPN runs on (level k has stride 2**k).
        "levels": [2, 3, 4],
        "sizes": [[11, 16], [22, 32], [45, 64]],
        # aspect ratio = anchor height / anchor width (jaw width / opening width of the grasp box)
        "aspect_ratios": [0.5, 0.7, 1.0],
    },
    "rpn": {
        "conv_channels": 64,
        "pre_nms_top_n_train": 1000,
        "post_nms_top_n_train": 300,
        "pre_nms_top_n_test": 500,
        "post_nms_top_n_test": 150,
        "nms_iou": 0.7,
        "fg_iou": 0.6,
        "bg_iou": 0.3,
        "batch_per_image": 256,
        "positive_fraction": 0.5,
        "min_size": 1.0,
    },
    "roi": {
        "levels": [2, 3, 4, 5],
        "output_size": 7,
        "sampling_ratio": 2,
        "canonical_scale": 224,
        "canonical_level": 4,
        "hidden_channels": 256,
        "fg_iou": 0.5,
        "bg_iou": 0.5,
        "batch_per_image": 128,
        "positive_fraction": 0.25,
        "box_weights": [10.0, 10.0, 5.0, 5.0],
        "score_threshold": 0.3,
        "nms_iou": 0.3,
        "detections_per_image": 40,
        "min_size": 1.0,
    },
    "segmentation": {
        "levels": [2, 3, 4, 5],
        "channels_per_level": 32,
        "dilation": 3,
    },
    "instance": {
        "coordconv": "rel+ddist+f25d",
        "radius_px": 96.0,
        "alpha": 8.0,
        "beta": 2.0,
        "depth_min_m": 1.0,
        "depth_max_m": 2.0,
        "focal_px": 525.0,
        "reduce_channels": 32,
        "channels": 32,
        "descriptor_channels": 32,
        "dilations": [1, 1, 1],
        "post_dilation": 1,
        "adain_eps": 1.0e-5,
        # grasp-axis maps after the CoordConv maps (coordconv.py); theta jitter in training, degrees
        "axis_maps": False,
        "axis_jitter_deg": 8.0,
        "proposals_per_image": 4,
        "max_masks_per_image": 40,
    },
    "loss": {
        "lambda_grasp": 1.0,
        "lambda_sem": 0.7,
        "lambda_inst": 0.7,
        "focal_gamma": 2.0,
        "sem_hard_fraction": 0.25,
        "smooth_l1_beta": 0.111111,
    },
    "train": {
        "data": "",
        "split": "training_0",
        "batch_size": 4,
        "lr": 0.02,
        "momentum": 0.9,
        "nesterov": True,
        "weight_decay": 0.0001,
        "warmup_iters": 300,
        "warmup_factor": 0.001,
        "schedule": "cosine",
        "iterations": 3000,
        "checkpoint_every": 100,
        "log_every": 10,
        "threads": 2,
        "rotation_deg": 360.0,
        "translate_px": 50.0,
        "grad_clip": 10.0,
        # parts of the network that learn; the others keep their weights and batch-norm statistics
        # (e.g. [instance_head] to train the instance head on a trained trunk)
        "trainable": ["all"],
    },
}

SCHEDULES = ("cosine", "step", "constant")


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


def _merge(defaults: dict, override: dict, source: str, prefix: str) -> dict:
    merged = copy.deepcopy(defaults)
    for key, value in override.items():
        dotted = f"{prefix}{key}"
        if key not in defaults:
            raise ConfigError(f"{source}: unknown key '{dotted}' (known: {', '.join(sorted(defaults))})")
        if isinstance(defaults[key], dict):
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: key '{dotted}' must be a mapping, got {value!r}")
            merged[key] = _merge(defaults[key], value, source, dotted + ".")
        else:
            merged[key] = value
    return merged


def _check_type(cfg: dict, defaults: dict, source: str, prefix: str) -> None:
    for key, default in defaults.items():
        value = cfg[key]
        dotted = f"{prefix}{key}"
        if isinstance(default, dict):
            _check_type(value, default, source, dotted + ".")
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{source}: key '{dotted}' must be true or false, got {value!r}")
        elif isinstance(default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{source}: key '{dotted}' must be a number, got {value!r}")
            if isinstance(default, int) and not isinstance(value, int):
                raise ConfigError(f"{source}: key '{dotted}' must be an integer, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"{source}: key '{dotted}' must be finite, got {value!r}")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ConfigError(f"{source}: key '{dotted}' must be a string, got {value!r}")
        elif isinstance(default, list):
            if not isinstance(value, list) or not value:
                raise ConfigError(f"{source}: key '{dotted}' must be a non-empty list, got {value!r}")


def _require(cond: bool, source: str, key: str, what: str, value: Any) -> None:
    if not cond:
        raise ConfigError(f"{source}: key '{key}' {what}, got {value!r}")


def validate(cfg: dict, source: str = "<config>") -> dict:
    """Checks types and ranges of a merged config; returns it unchanged or raises ConfigError."""
    _check_type(cfg, DEFAULTS, source, "")
    inp, bb, anc, rpn, roi = cfg["input"], cfg["backbone"], cfg["anchors"], cfg["rpn"], cfg["roi"]
    seg, ins, loss, tr = cfg["segmentation"], cfg["instance"], cfg["loss"], cfg["train"]
    for key in ("width", "height"):
        _require(inp[key] >= 64 and inp[key] % 32 == 0, source, f"input.{key}",
                 "must be a multiple of 32 and at least 64", inp[key])
    for key in ("mean_bgr", "std_bgr"):
        _require(len(inp[key]) == 3 and all(isinstance(v, (int, float)) for v in inp[key]), source,
                 f"input.{key}", "must be three numbers", inp[key])
    _require(all(v > 0 for v in inp["std_bgr"]), source, "input.std_bgr", "must be positive", inp["std_bgr"])
    _require(bb["depth"] in BACKBONE_DEPTHS, source, "backbone.depth", f"must be one of {BACKBONE_DEPTHS}",
             bb["depth"])
    for key in ("base_width", "fpn_channels"):
        _require(bb[key] >= 4, source, f"backbone.{key}", "must be at least 4", bb[key])
    _require(0 <= bb["frozen_stages"] <= 4, source, "backbone.frozen_stages", "must be in 0..4",
             bb["frozen_stages"])
    _require(all(isinstance(v, int) and 2 <= v <= 6 for v in anc["levels"]), source, "anchors.levels",
             "must be FPN levels in 2..6", anc["levels"])
    _require(len(anc["sizes"]) == len(anc["levels"]), source, "anchors.sizes",
             "must give one list of sizes per level in anchors.levels", anc["sizes"])
    n_sizes = {len(s) if isinstance(s, list) else -1 for s in anc["sizes"]}
    _require(len(n_sizes) == 1 and min(n_sizes) >= 1, source, "anchors.sizes",
             "must be lists of equal, non-zero length (one anchor count for the shared RPN head)",
             anc["sizes"])
    _require(all(isinstance(v, (int, float)) and v > 0 for s in anc["sizes"] for v in s), source,
             "anchors.sizes", "must be positive numbers", anc["sizes"])
    _require(all(isinstance(v, (int, float)) and v > 0 for v in anc["aspect_ratios"]), source,
             "anchors.aspect_ratios", "must be positive numbers", anc["aspect_ratios"])
    for key in ("nms_iou", "fg_iou", "bg_iou", "positive_fraction"):
        _require(0 < rpn[key] <= 1, source, f"rpn.{key}", "must be in (0, 1]", rpn[key])
    _require(rpn["bg_iou"] <= rpn["fg_iou"], source, "rpn.bg_iou", "must not exceed rpn.fg_iou", rpn["bg_iou"])
    for key in ("pre_nms_top_n_train", "post_nms_top_n_train", "pre_nms_top_n_test", "post_nms_top_n_test",
                "batch_per_image", "conv_channels"):
        _require(rpn[key] >= 1, source, f"rpn.{key}", "must be at least 1", rpn[key])
    _require(all(isinstance(v, int) and 2 <= v <= 5 for v in roi["levels"]) and roi["levels"] == sorted(roi["levels"]),
             source, "roi.levels", "must be increasing FPN levels in 2..5", roi["levels"])
    _require(len(roi["box_weights"]) == 4 and all(v > 0 for v in roi["box_weights"]), source, "roi.box_weights",
             "must be four positive numbers", roi["box_weights"])
    for key in ("fg_iou", "bg_iou", "positive_fraction", "nms_iou"):
        _require(0 < roi[key] <= 1, source, f"roi.{key}", "must be in (0, 1]", roi[key])
    _require(0 <= roi["score_threshold"] < 1, source, "roi.score_threshold", "must be in [0, 1)",
             roi["score_threshold"])
    for key in ("output_size", "sampling_ratio", "hidden_channels", "batch_per_image", "detections_per_image"):
        _require(roi[key] >= 1, source, f"roi.{key}", "must be at least 1", roi[key])
    _require(seg["levels"] == [2, 3, 4, 5][: len(seg["levels"])], source, "segmentation.levels",
             "must be the first FPN levels starting at 2 (e.g. [2, 3, 4, 5])", seg["levels"])
    _require(seg["channels_per_level"] >= 2, source, "segmentation.channels_per_level", "must be at least 2",
             seg["channels_per_level"])
    _require(seg["dilation"] >= 1, source, "segmentation.dilation", "must be at least 1", seg["dilation"])
    _require(ins["coordconv"] in COORDCONV_VARIANTS, source, "instance.coordconv",
             f"must be one of {', '.join(COORDCONV_VARIANTS)}", ins["coordconv"])
    for key in ("radius_px", "alpha", "beta", "focal_px"):
        _require(ins[key] > 0, source, f"instance.{key}", "must be positive", ins[key])
    _require(0 <= ins["depth_min_m"] < ins["depth_max_m"], source, "instance.depth_max_m",
             "must exceed instance.depth_min_m (working depth range)", ins["depth_max_m"])
    for key in ("reduce_channels", "channels", "descriptor_channels", "proposals_per_image",
                "max_masks_per_image", "post_dilation"):
        _require(ins[key] >= 1, source, f"instance.{key}", "must be at least 1", ins[key])
    _require(len(ins["dilations"]) == 3 and all(isinstance(v, int) and 1 <= v <= 8 for v in ins["dilations"]),
             source, "instance.dilations", "must be three integers in 1..8 (one per 3x3 conv)", ins["dilations"])
    _require(0 <= ins["axis_jitter_deg"] <= 90, source, "instance.axis_jitter_deg", "must be in [0, 90]",
             ins["axis_jitter_deg"])
    _require(0 < ins["adain_eps"] <= 1, source, "instance.adain_eps", "must be in (0, 1]", ins["adain_eps"])
    for key in ("lambda_grasp", "lambda_sem", "lambda_inst", "focal_gamma", "smooth_l1_beta"):
        _require(loss[key] >= 0, source, f"loss.{key}", "must not be negative", loss[key])
    _require(0 < loss["sem_hard_fraction"] <= 1, source, "loss.sem_hard_fraction", "must be in (0, 1]",
             loss["sem_hard_fraction"])
    for key in ("batch_size", "iterations", "checkpoint_every", "log_every", "threads"):
        _require(tr[key] >= 1, source, f"train.{key}", "must be at least 1", tr[key])
    for key in ("lr", "warmup_factor"):
        _require(tr[key] > 0, source, f"train.{key}", "must be positive", tr[key])
    parts = ("all",) + NETWORK_PARTS
    _require(all(isinstance(v, str) and v in parts for v in tr["trainable"]), source, "train.trainable",
             f"must list parts of the network: {', '.join(parts)}", tr["trainable"])
    for key in ("momentum", "weight_decay", "warmup_iters", "rotation_deg", "translate_px", "grad_clip"):
        _require(tr[key] >= 0, source, f"train.{key}", "must not be negative", tr[key])
    _require(tr["schedule"] in SCHEDULES, source, "train.schedule", f"must be one of {', '.join(SCHEDULES)}",
             tr["schedule"])
    _require(isinstance(cfg["seed"], int) and cfg["seed"] >= 0, source, "seed", "must be a non-negative integer",
             cfg["seed"])
    _require(bool(cfg["name"]) and all(c.isalnum() or c in "-_." for c in cfg["name"]), source, "name",
             "must be a non-empty name of letters, digits, '-', '_' or '.'", cfg["name"])
    return cfg


def from_dict(override: dict | None = None, source: str = "<config>") -> dict:
    """Defaults overridden by ``override`` (a nested dict), validated."""
    merged = _merge(DEFAULTS, override or {}, source, "")
    return validate(merged, source)


def load(path: str | os.PathLike) -> dict:
    """Loads and validates a YAML config file; raises ConfigError naming the file on any problem."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return from_dict(data, path)


def dump(cfg: dict, path: str | os.PathLike) -> None:
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(cfg, f, sort_keys=False)
