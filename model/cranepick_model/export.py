"""Export of a trained network to model/weights/<name>/ for the C++ runtime (DESIGN.md §3, §6).

    cd model && /usr/bin/python3 -m cranepick_model.export --checkpoint RUN/model.pt --name default \
        [--out weights] [--eval-data DIR] [--card-notes FILE]

Writes trunk.onnx, grasp_head.onnx (its fully connected layers as Gemm), instance_head.onnx, the same
instance head split into instance_shared.onnx (once per frame) and instance_tail.onnx (once per mask)
(opset 11), manifest.json, MODEL_CARD.md and model.pt. The ONNX graphs are made OpenCV-4.6-safe:
torch's Identity nodes that share deduplicated initializers are replaced by copies of the
initializer, and graphs containing Unsqueeze are refused. Before writing, each graph is loaded in
cv2.dnn and compared with the trained PyTorch modules on random inputs; the export fails when any
output differs by more than 1e-4.
"""

from __future__ import annotations

import argparse
import copy
import io
import json
import os
import sys
import time

import numpy as np
import onnx
from onnx import numpy_helper
import torch
from torch import nn

from . import coordconv, manifest as manifest_mod, paths
from .checkpoint import load_network
from .evaluate import evaluate_weights
from .graphs import GraspHeadGraph, InstanceHeadGraph, InstanceSharedGraph, InstanceTailGraph, TrunkGraph
from .metrics import format_line
from .network import SEG_STRIDE

OPSET = 11
PARITY_TOLERANCE = 1e-4
# With --allow-relative-parity an export may differ by up to 1e-4 x this (0.1; mask logits are O(10)). The
# default model needed it until AdaIN's spatial means were split into two single-axis ReduceMeans (OpenCV
# sums a ReduceMean over axes (2, 3) sequentially in float32; see segmentation.spatial_mean and
# docs/model.md "Known gaps"); it remains for a head whose AdaIN divides by very small standard deviations.
RELATIVE_SCALE_CAP = 1000.0


def make_opencv_safe(model: onnx.ModelProto) -> onnx.ModelProto:
    """Replaces each Identity node whose input is an initializer by a copy of that initializer under
    the node's output name; raises ValueError for operators OpenCV 4.6 rejects (Unsqueeze)."""
    graph = model.graph
    inits = {i.name: i for i in graph.initializer}
    keep = []
    for node in graph.node:
        if node.op_type == "Identity" and node.input[0] in inits:
            copy_init = copy.deepcopy(inits[node.input[0]])
            copy_init.name = node.output[0]
            graph.initializer.append(copy_init)
            inits[copy_init.name] = copy_init
        else:
            keep.append(node)
    del graph.node[:]
    graph.node.extend(keep)
    bad = sorted({n.op_type for n in graph.node if n.op_type in ("Unsqueeze", "Identity")})
    if bad:
        raise ValueError(f"exported graph contains operators OpenCV 4.6 DNN rejects: {', '.join(bad)}")
    onnx.checker.check_model(model)
    return model


def _export(module: nn.Module, args, input_names, output_names, dynamic_axes=None) -> bytes:
    buf = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(module, args, buf, opset_version=OPSET, input_names=input_names,
                          output_names=output_names, dynamic_axes=dynamic_axes, do_constant_folding=True)
    model = make_opencv_safe(onnx.load_from_string(buf.getvalue()))
    return model.SerializeToString()


def example_inputs(cfg: dict, seed: int = 0, num_rois: int = 5):
    g = torch.Generator().manual_seed(seed)
    h, w = cfg["input"]["height"], cfg["input"]["width"]
    seg_ch = cfg["segmentation"]["channels_per_level"] * len(cfg["segmentation"]["levels"])
    k = coordconv.instance_channels(cfg["instance"])
    roi = cfg["roi"]["output_size"]
    return {
        "image": torch.randn(1, 3, h, w, generator=g),
        "roi_features": torch.randn(num_rois, cfg["backbone"]["fpn_channels"], roi, roi, generator=g),
        "seg_features": torch.randn(1, seg_ch, h // SEG_STRIDE, w // SEG_STRIDE, generator=g),
        "coord_maps": torch.rand(1, k, h // SEG_STRIDE, w // SEG_STRIDE, generator=g) * 2 - 1,
        "descriptor": torch.randn(1, seg_ch, 1, 1, generator=g),
    }


def export_graphs(net) -> dict[str, bytes]:
    """The ONNX graphs (serialised) of a network, OpenCV-safe: trunk, grasp head, the whole instance
    head (one graph, for runtimes that read the first manifest layout) and the same split in two."""
    net = net.eval()
    cfg = net.cfg
    ex = example_inputs(cfg)
    trunk = _export(TrunkGraph(net), (ex["image"],), ["image"], manifest_mod.trunk_output_names(cfg))
    grasp = _export(GraspHeadGraph(net), (ex["roi_features"],), ["roi_features"], ["class_logits", "box_deltas"],
                    {"roi_features": {0: "n"}, "class_logits": {0: "n"}, "box_deltas": {0: "n"}})
    inst = _export(InstanceHeadGraph(net), (ex["seg_features"], ex["coord_maps"], ex["descriptor"]),
                   ["seg_features", "coord_maps", "descriptor"], ["mask_logits"])
    with torch.no_grad():
        shared = InstanceSharedGraph(net)(ex["seg_features"])
    inst_shared = _export(InstanceSharedGraph(net), (ex["seg_features"],), ["seg_features"], ["instance_shared"])
    inst_tail = _export(InstanceTailGraph(net), (shared, ex["coord_maps"], ex["descriptor"]),
                        ["instance_shared", "coord_maps", "descriptor"], ["mask_logits"])
    return {"trunk.onnx": trunk, "grasp_head.onnx": grasp, "instance_head.onnx": inst,
            "instance_shared.onnx": inst_shared, "instance_tail.onnx": inst_tail}


def parity_check(net, graphs: dict[str, bytes], seeds=(0, 1)) -> dict:
    """Max |OpenCV DNN - PyTorch| per graph output over random inputs (and several RoI counts). The
    reference is the trained modules themselves (``net.trunk``, ``net.grasp_head``,
    ``net.instance_head``), so the rewritten graphs (the grasp head as Gemm, the instance head split
    into instance_shared.onnx and instance_tail.onnx, run one after the other as the runtime does)
    are checked against what was trained, not against their own rewrite."""
    import cv2

    net = net.eval()
    cfg = net.cfg
    result: dict[str, float] = {}

    def load(name):
        return cv2.dnn.readNetFromONNX(np.frombuffer(graphs[name], np.uint8))

    def record(key, got, want):
        result[key] = max(result.get(key, 0.0), float(np.abs(got - want.numpy()).max()))

    trunk_cv, grasp_cv, inst_cv = load("trunk.onnx"), load("grasp_head.onnx"), load("instance_head.onnx")
    shared_cv, tail_cv = load("instance_shared.onnx"), load("instance_tail.onnx")
    names = manifest_mod.trunk_output_names(cfg)
    k = coordconv.instance_channels(cfg["instance"])
    for seed in seeds:
        ex = example_inputs(cfg, seed, num_rois=1 + 6 * seed)
        with torch.no_grad():
            ref = TrunkGraph(net)(ex["image"])
            # the instance head sees segmentation features the trunk makes, not arbitrary noise
            seg = ref[names.index("seg_features")]
            ex["seg_features"] = seg.contiguous()
            ex["descriptor"] = seg[:, :, seg.shape[2] // 2, seg.shape[3] // 2][:, :, None, None].contiguous()
            ref_g = net.grasp_head(ex["roi_features"])
            ref_i = net.instance_head(ex["seg_features"], ex["coord_maps"], ex["descriptor"])
            ref_s = net.instance_head.shared_features(ex["seg_features"])
        trunk_cv.setInput(ex["image"].numpy(), "image")
        for n, o, r in zip(names, trunk_cv.forward(names), ref):
            record(f"trunk/{n}", o, r)
        grasp_cv.setInput(ex["roi_features"].numpy(), "roi_features")
        for n, o, r in zip(["class_logits", "box_deltas"], grasp_cv.forward(["class_logits", "box_deltas"]), ref_g):
            record(f"grasp_head/{n}", o, r)
        inst_cv.setInput(ex["seg_features"].numpy(), "seg_features")
        if k:
            inst_cv.setInput(ex["coord_maps"].numpy(), "coord_maps")
        inst_cv.setInput(ex["descriptor"].numpy(), "descriptor")
        record("instance_head/mask_logits", inst_cv.forward("mask_logits"), ref_i)
        shared_cv.setInput(ex["seg_features"].numpy(), "seg_features")
        shared = shared_cv.forward("instance_shared")
        record("instance_shared/instance_shared", shared, ref_s)
        tail_cv.setInput(shared, "instance_shared")
        if k:
            tail_cv.setInput(ex["coord_maps"].numpy(), "coord_maps")
        tail_cv.setInput(ex["descriptor"].numpy(), "descriptor")
        record("instance_tail/mask_logits", tail_cv.forward("mask_logits"), ref_i)
    return result


def write_model_card(path: str, manifest: dict, notes: str = "") -> None:
    cfg = manifest["config"]
    tr = manifest.get("training", {})
    mt = manifest.get("metrics", {})
    lines = [
        f"# Model card: {manifest['name']}",
        "",
        "Joint grasp detection, fore-/background and depth-aware instance segmentation for log picking",
        "(paper §4; DESIGN.md §3 \"Model artefact\"). Graphs: `trunk.onnx`, `grasp_head.onnx`,",
        "`instance_head.onnx` and the same instance head split into `instance_shared.onnx` (once per frame)",
        "and `instance_tail.onnx` (once per mask) (ONNX opset 11, checked in OpenCV 4.6 DNN);",
        "`manifest.json` holds every number the runtime needs; `model.pt` the PyTorch weights the graphs",
        "came from.",
        "",
        "## Architecture",
        "",
        f"- Backbone: ResNet-{cfg['backbone']['depth']} (base width {cfg['backbone']['base_width']}) + FPN "
        f"({cfg['backbone']['fpn_channels']} channels), input {cfg['input']['width']}x{cfg['input']['height']} BGR.",
        "- **Trained from scratch**: no pretrained ImageNet weights can be had on this machine (no downloads);",
        "  the paper starts from ImageNet and freezes the first two stages.",
        f"- Grasp branch: RPN on P{min(cfg['anchors']['levels'])}-P{max(cfg['anchors']['levels'])}, anchor sizes "
        f"{cfg['anchors']['sizes']}, ratios (h/w) {cfg['anchors']['aspect_ratios']}; RoIAlign "
        f"{cfg['roi']['output_size']}x{cfg['roi']['output_size']} on P{cfg['roi']['levels'][0]}-P{cfg['roi']['levels'][-1]}; 18 orientation bins + invalid.",
        f"- Segmentation: Mini-DeepLab x{len(cfg['segmentation']['levels'])} at {cfg['segmentation']['channels_per_level']} channels "
        f"each (stride 4); semantic 1x1 head; AdaIN instance head with CoordConv `{cfg['instance']['coordconv']}` "
        f"(R = {cfg['instance']['radius_px']} input px, alpha = {cfg['instance']['alpha']}, depth range "
        f"{cfg['instance']['depth_min_m']}-{cfg['instance']['depth_max_m']} m).",
        "",
        "## Training",
        "",
    ]
    for key in ("state", "command", "train_data", "train_scenes", "iterations", "of_iterations", "batch_size",
                "seconds", "images_per_s", "checkpoint"):
        if key in tr:
            lines.append(f"- {key}: `{tr[key]}`" if key == "command" else f"- {key}: {tr[key]}")
    if not tr:
        lines.append("- (no training information recorded)")
    lines += ["", "## Evaluation", ""]
    if mt:
        for key, value in mt.items():
            lines.append(f"- {key}: {value}")
    else:
        lines.append("- (not evaluated at export)")
    lines += ["", "## Parity (OpenCV DNN vs PyTorch, max abs difference on random inputs)", ""]
    for key, value in manifest.get("parity", {}).items():
        lines.append(f"- {key}: {value:.2e}")
    if notes:
        lines += ["", "## Notes", "", notes.strip()]
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def export_model(net, out_dir: str, *, training: dict | None = None, metrics: dict | None = None,
                 notes: str = "", extra_state: dict | None = None, allow_relative: bool = False) -> dict:
    """Writes the whole artefact to ``out_dir``; returns the manifest. Raises RuntimeError on parity failure."""
    graphs = export_graphs(net)
    parity = parity_check(net, graphs)
    worst = max(parity.values())
    if worst > PARITY_TOLERANCE:
        if not allow_relative or worst > PARITY_TOLERANCE * RELATIVE_SCALE_CAP:
            raise RuntimeError(f"OpenCV DNN differs from PyTorch by {worst:.3g} (> {PARITY_TOLERANCE}): {parity}")
        print(f"export: WARNING: OpenCV DNN differs from PyTorch by {worst:.3g} (> {PARITY_TOLERANCE} absolute); "
              f"written because --allow-relative-parity was given", file=sys.stderr)
    os.makedirs(out_dir, exist_ok=True)
    for name, blob in graphs.items():
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(blob)
    manifest = paths.portable_tree(
        manifest_mod.build_manifest(net.cfg, training=training, metrics=metrics, parity=parity))
    with open(os.path.join(out_dir, "manifest.json"), "w", encoding="utf-8") as f:
        json.dump(manifest, f, indent=1)
    state = {"config": paths.portable_tree(net.cfg), "model": net.state_dict()}
    if extra_state:
        state.update(extra_state)
    torch.save(state, os.path.join(out_dir, "model.pt"))
    write_model_card(os.path.join(out_dir, "MODEL_CARD.md"), manifest, notes)
    return manifest


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.export", description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", required=True, help="model.pt or checkpoint.pt of a training run")
    parser.add_argument("--name", help="model name (default: the config's name)")
    parser.add_argument("--out", default="weights", help="parent folder of <name>/ (default: weights)")
    parser.add_argument("--eval-data", help="dataset folder to evaluate the exported graphs on (recorded in the card)")
    parser.add_argument("--eval-split", default="validation_0")
    parser.add_argument("--eval-limit", type=int, help="evaluate only the first N images of --eval-data")
    parser.add_argument("--card-notes", help="text file appended to MODEL_CARD.md under Notes")
    parser.add_argument("--allow-relative-parity", action="store_true",
                        help="write graphs differing from PyTorch by up to 0.1 (instead of 1e-4), with a warning")
    args = parser.parse_args(argv)
    torch.set_num_threads(2)
    try:
        net, state = load_network(args.checkpoint)
    except (FileNotFoundError, ValueError) as e:
        print(f"export: {e}", file=sys.stderr)
        return 2
    if args.name:
        net.cfg["name"] = args.name
    out_dir = os.path.join(args.out, net.cfg["name"])
    notes = ""
    if args.card_notes:
        try:
            with open(args.card_notes, encoding="utf-8") as f:
                notes = f.read()
        except OSError as e:
            print(f"export: cannot read --card-notes: {e}", file=sys.stderr)
            return 2
    training = dict(state.get("training", {}))
    if not training and "iteration" in state:  # an intermediate training checkpoint
        bs = net.cfg["train"]["batch_size"]
        training = {"iterations": state["iteration"], "of_iterations": net.cfg["train"]["iterations"],
                    "seconds": round(state["seconds"], 1), "batch_size": bs,
                    "images_per_s": round(state["iteration"] * bs / max(state["seconds"], 1e-9), 3),
                    "state": "intermediate checkpoint of a run still in progress"}
    training.setdefault("checkpoint", os.path.abspath(args.checkpoint))
    t0 = time.time()
    manifest = export_model(net, out_dir, training=training, notes=notes, allow_relative=args.allow_relative_parity)
    print(f"export: wrote {out_dir} in {time.time() - t0:.1f} s; parity max diff {max(manifest['parity'].values()):.2e}")
    if args.eval_data:
        summary = evaluate_weights(out_dir, args.eval_data, args.eval_split, limit=args.eval_limit)
        manifest["metrics"] = dict(summary, data=paths.portable(os.path.abspath(args.eval_data)),
                                   split=args.eval_split)
        with open(os.path.join(out_dir, "manifest.json"), "w", encoding="utf-8") as f:
            json.dump(manifest, f, indent=1)
        write_model_card(os.path.join(out_dir, "MODEL_CARD.md"), manifest, notes)
        print(format_line(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
