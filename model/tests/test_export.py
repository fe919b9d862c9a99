"""The export round trip: OpenCV 4.6 DNN runs the three graphs with PyTorch's outputs within 1e-4,
and the reference pipeline gives the same detections through either engine."""

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import onnx
import pytest
import torch
from onnx import helper, numpy_helper

from conftest import MODEL_DIR
from cranepick_model import coordconv, export, graphs, manifest as manifest_mod, runtime
from cranepick_model.evaluate import evaluate_items
from cranepick_model.segmentation import AdaIN, spatial_mean

GRAPHS = ("trunk.onnx", "grasp_head.onnx", "instance_head.onnx", "instance_shared.onnx", "instance_tail.onnx")


@pytest.fixture(scope="module")
def exported(trained_tiny, tmp_path_factory):
    net, scenes = trained_tiny
    out = tmp_path_factory.mktemp("weights") / "tiny"
    m = export.export_model(net, str(out), training={"command": "test"}, metrics={"note": "test"})
    return net, scenes, str(out), m


def test_artefact_files_and_sizes(exported):
    _, _, out, m = exported
    for name in ("trunk.onnx", "grasp_head.onnx", "instance_head.onnx", "instance_shared.onnx", "instance_tail.onnx",
                 "manifest.json", "MODEL_CARD.md", "model.pt"):
        assert os.path.isfile(os.path.join(out, name)), name
    card = open(os.path.join(out, "MODEL_CARD.md")).read()
    assert "from scratch" in card and "Parity" in card


def test_graphs_are_opencv_safe(exported):
    _, _, out, _ = exported
    for name in GRAPHS:
        model = onnx.load(os.path.join(out, name))
        assert model.opset_import[0].version == export.OPSET
        ops = {n.op_type for n in model.graph.node}
        assert "Identity" not in ops and "Unsqueeze" not in ops, (name, ops)


def test_opencv_matches_torch_within_1e4(exported):
    net, _, out, m = exported
    assert max(m["parity"].values()) <= 1e-4
    # independently of the exporter's own check: fresh inputs, the files on disk
    ex = export.example_inputs(net.cfg, seed=7, num_rois=3)
    trunk = cv2.dnn.readNetFromONNX(os.path.join(out, "trunk.onnx"))
    trunk.setInput(ex["image"].numpy(), "image")
    names = m["graphs"]["trunk"]["outputs"]
    with torch.no_grad():
        ref = graphs.TrunkGraph(net)(ex["image"])
    for name, got, want in zip(names, trunk.forward(names), ref):
        assert got.shape == tuple(want.shape), name
        assert np.abs(got - want.numpy()).max() <= 1e-4, name
    head = cv2.dnn.readNetFromONNX(os.path.join(out, "grasp_head.onnx"))
    for n in (1, 3, 17):
        rois = torch.randn(n, *ex["roi_features"].shape[1:])
        head.setInput(rois.numpy(), "roi_features")
        cls, deltas = head.forward(["class_logits", "box_deltas"])
        with torch.no_grad():
            rc, rd = net.grasp_head(rois)
        assert cls.shape == tuple(rc.shape) and deltas.shape == tuple(rd.shape)
        assert np.abs(cls - rc.numpy()).max() <= 1e-4 and np.abs(deltas - rd.numpy()).max() <= 1e-4
    inst = cv2.dnn.readNetFromONNX(os.path.join(out, "instance_head.onnx"))
    for name in ("seg_features", "coord_maps", "descriptor"):
        inst.setInput(ex[name].numpy(), name)
    with torch.no_grad():
        ri = net.instance_head(ex["seg_features"], ex["coord_maps"], ex["descriptor"])
    assert np.abs(inst.forward("mask_logits") - ri.numpy()).max() <= 1e-4


def test_split_instance_head_in_opencv_equals_the_trained_head(exported):
    """instance_shared.onnx once, then instance_tail.onnx per mask, in OpenCV: the trained module's
    logits for every mask, with one shared result serving them all."""
    net, _, out, m = exported
    assert {"instance_shared/instance_shared", "instance_tail/mask_logits"} <= set(m["parity"])
    ex = export.example_inputs(net.cfg, seed=5)
    with torch.no_grad():
        seg = graphs.TrunkGraph(net)(ex["image"])[m["graphs"]["trunk"]["outputs"].index("seg_features")]
    shared_net = cv2.dnn.readNetFromONNX(os.path.join(out, "instance_shared.onnx"))
    tail = cv2.dnn.readNetFromONNX(os.path.join(out, "instance_tail.onnx"))
    shared_net.setInput(seg.numpy(), "seg_features")
    shared = shared_net.forward("instance_shared").copy()
    assert list(shared.shape) == m["graphs"]["instance_shared"]["output_shapes"]["instance_shared"]
    assert list(shared.shape) == m["graphs"]["instance_tail"]["inputs"]["instance_shared"]
    g = torch.Generator().manual_seed(3)
    for row, col in ((0, 0), (seg.shape[2] // 2, seg.shape[3] // 3), (seg.shape[2] - 1, seg.shape[3] - 1)):
        maps = torch.rand(ex["coord_maps"].shape, generator=g) * 2 - 1
        desc = seg[:, :, row, col][:, :, None, None].contiguous()
        tail.setInput(shared, "instance_shared")
        tail.setInput(maps.numpy(), "coord_maps")
        tail.setInput(desc.numpy(), "descriptor")
        with torch.no_grad():
            want = net.instance_head(seg, maps, desc).numpy()
        assert np.abs(tail.forward("mask_logits") - want).max() <= 1e-4


def test_grasp_head_graph_has_no_convolution(exported):
    _, _, out, _ = exported
    ops = {n.op_type for n in onnx.load(os.path.join(out, "grasp_head.onnx")).graph.node}
    assert "Conv" not in ops and "Gemm" in ops, ops


def test_manifest_has_what_the_runtime_needs(exported):
    net, _, out, _ = exported
    m = runtime.load_manifest(out)
    cfg = net.cfg
    assert m["input"]["width"] == cfg["input"]["width"] and m["input"]["mean"] == cfg["input"]["mean_bgr"]
    assert m["roi"]["num_classes"] == 19 and m["roi"]["invalid_class"] == 0
    assert m["roi"]["box_weights"] == [10.0, 10.0, 5.0, 5.0]
    assert m["instance"]["coordconv"]["variant"] == cfg["instance"]["coordconv"]
    assert m["instance"]["coordconv"]["channels"] == coordconv.num_channels(cfg["instance"]["coordconv"])
    assert len(m["anchors"]["cell_anchors"]) == len(cfg["anchors"]["levels"])
    assert m["graphs"]["instance_head"]["batch"] == 1
    assert m["angles"]["num_bins"] == 18 and m["angles"]["bin_deg"] == 10.0


def test_opencv_engine_reads_both_manifest_layouts(exported):
    """A manifest without instance_shared/instance_tail (the first layout) runs instance_head.onnx
    whole for every mask and gives the same detections as the split."""
    _, scenes, out, _ = exported
    m = runtime.load_manifest(out)
    old = json.loads(json.dumps(m))
    del old["graphs"]["instance_shared"], old["graphs"]["instance_tail"]
    split, whole = runtime.OpenCVEngine(out, m), runtime.OpenCVEngine(out, old)
    assert split.split and not whole.split and "instance_head" not in split.nets
    a, b = runtime.Pipeline(m, split)(scenes[0]["rgb"], scenes[0]["depth"]), \
        runtime.Pipeline(old, whole)(scenes[0]["rgb"], scenes[0]["depth"])
    assert len(a["grasps"]) > 0
    np.testing.assert_array_equal(a["grasps"], b["grasps"])
    assert (a["masks"] != b["masks"]).mean() < 1e-4


def test_pipeline_same_detections_through_both_engines(exported):
    net, scenes, out, _ = exported
    m = runtime.load_manifest(out)
    cv_pipe = runtime.Pipeline(m, runtime.OpenCVEngine(out, m))
    torch_pipe = runtime.Pipeline(manifest_mod.build_manifest(net.cfg), runtime.TorchEngine(net))
    total = 0
    for s in scenes:
        a, b = cv_pipe(s["rgb"], s["depth"]), torch_pipe(s["rgb"], s["depth"])
        assert a["grasps"].shape == b["grasps"].shape
        np.testing.assert_allclose(a["grasps"], b["grasps"], atol=1e-2)
        np.testing.assert_allclose(a["scores"], b["scores"], atol=1e-4)
        assert (a["masks"] != b["masks"]).mean() < 1e-3
        assert (a["foreground"] != b["foreground"]).mean() < 1e-3
        total += len(a["grasps"])
    assert total > 0
    summary_cv = evaluate_items(cv_pipe, scenes)
    summary_torch = evaluate_items(torch_pipe, scenes)
    for key in ("grasp_acc", "inst_iou", "fgbg_iou"):
        assert summary_cv[key] == pytest.approx(summary_torch[key], abs=0.02)


def test_identity_nodes_become_initializer_copies():
    w = numpy_helper.from_array(np.ones((2,), np.float32), "w")
    graph = helper.make_graph(
        [helper.make_node("Identity", ["w"], ["w_copy"]), helper.make_node("Add", ["x", "w"], ["y"]),
         helper.make_node("Mul", ["y", "w_copy"], ["z"])],
        "g", [helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [2])],
        [helper.make_tensor_value_info("z", onnx.TensorProto.FLOAT, [2])], [w])
    model = export.make_opencv_safe(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)]))
    assert [n.op_type for n in model.graph.node] == ["Add", "Mul"]
    assert {i.name for i in model.graph.initializer} == {"w", "w_copy"}
    bad = helper.make_graph([helper.make_node("Unsqueeze", ["x"], ["y"], axes=[0])], "g",
                            [helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [2, 2])],
                            [helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1, 2, 2])])
    with pytest.raises(ValueError, match="Unsqueeze"):
        export.make_opencv_safe(helper.make_model(bad, opset_imports=[helper.make_opsetid("", 11)]))


class _AdaINGraph(torch.nn.Module):
    def __init__(self, adain):
        super().__init__()
        self.adain = adain

    def forward(self, x, descriptor):
        return self.adain(x, descriptor)


def test_adain_parity_where_a_channel_mean_dwarfs_its_std():
    """OpenCV 4.6 sums a ReduceMean over axes (2, 3) sequentially in float32 (relative error ~1e-5 over
    a 72 x 96 map); with means of 100 and stds of 1 that gave 1.7e-4 after AdaIN. Its spatial means are
    exported as single-axis ReduceMeans, which keep it within 1e-4 (3e-5 measured)."""
    torch.manual_seed(0)
    graph = _AdaINGraph(AdaIN(8, 8, 8)).eval()
    g = torch.Generator().manual_seed(1)
    x = 100 + torch.randn(1, 8, 72, 96, generator=g)
    d = torch.randn(1, 8, 1, 1, generator=g)
    model = onnx.load_from_string(export._export(graph, (x, d), ["x", "descriptor"], ["y"]))
    means = [n for n in model.graph.node if n.op_type == "ReduceMean"]
    assert len(means) == 4 and all(len(helper.get_attribute_value(a)) == 1 for n in means
                                   for a in n.attribute if a.name == "axes")
    net = cv2.dnn.readNetFromONNX(np.frombuffer(model.SerializeToString(), np.uint8))
    net.setInput(x.numpy(), "x")
    net.setInput(d.numpy(), "descriptor")
    with torch.no_grad():
        want = graph(x, d).numpy()
    assert np.abs(net.forward("y") - want).max() <= 1e-4
    assert torch.allclose(spatial_mean(x), x.mean(dim=(2, 3), keepdim=True), rtol=1e-6, atol=0)


def _write_frame(tmp_path, scene):
    rgb = tmp_path / "rgb.png"
    depth = tmp_path / "depth.png"
    cv2.imwrite(str(rgb), scene["rgb"])
    mm = np.where(np.isfinite(scene["depth"]), np.round(scene["depth"] * 1000), 0).astype(np.uint16)
    cv2.imwrite(str(depth), mm)
    return rgb, depth


def test_infer_cli_writes_json(exported, tmp_path):
    _, scenes, out, _ = exported
    rgb, depth = _write_frame(tmp_path, scenes[0])
    result = tmp_path / "det.json"
    r = subprocess.run([sys.executable, "-m", "cranepick_model.infer", "--weights", out, "--rgb", str(rgb),
                        "--depth", str(depth), "--out", str(result), "--masks", str(tmp_path / "masks")],
                       cwd=MODEL_DIR, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    det = json.loads(result.read_text())
    assert det["width"] == 256 and det["height"] == 192 and det["model"] == "tiny"
    assert len(det["grasps"]) > 0
    scores = [g["score"] for g in det["grasps"]]
    assert scores == sorted(scores, reverse=True)
    assert {"x", "y", "w", "h", "theta_deg", "score", "mask_area"} <= set(det["grasps"][0])
    r = subprocess.run([sys.executable, "-m", "cranepick_model.infer", "--weights", out, "--rgb",
                        str(tmp_path / "nope.png"), "--depth", str(depth), "--out", str(result)],
                       cwd=MODEL_DIR, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "nope.png" in r.stderr


def test_evaluate_cli_reports_missing_inputs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "cranepick_model.evaluate", "--weights", str(tmp_path / "none"),
                        "--data", str(tmp_path)], cwd=MODEL_DIR, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--weights" in r.stderr
    r = subprocess.run([sys.executable, "-m", "cranepick_model.evaluate", "--weights", str(tmp_path),
                        "--data", str(tmp_path)], cwd=MODEL_DIR, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("evaluate: ") and str(tmp_path) in r.stderr


def test_manifest_and_card_name_no_absolute_path(tmp_path):
    from cranepick_model import paths

    inside = os.path.join(paths.REPOSITORY, "build", "datasets", "train")
    assert paths.portable(inside) == "build/datasets/train"
    assert paths.portable("/srv/runs/datasets/heldout") == ".../datasets/heldout"
    assert paths.portable("relative/dir") == "relative/dir"
    command = f"python3 -m cranepick_model.train --data {inside} --out /srv/runs/train/head5 --no-progress"
    assert paths.portable_text(command) == (
        "python3 -m cranepick_model.train --data build/datasets/train --out .../train/head5 --no-progress")
    tree = paths.portable_tree({"training": {"command": command, "checkpoint": "/srv/runs/train/model.pt"},
                                "sizes": [1, 2], "note": "cv2.resize INTER_LINEAR to width x height"})
    assert tree["training"]["checkpoint"] == ".../train/model.pt"
    assert tree["sizes"] == [1, 2] and tree["note"] == "cv2.resize INTER_LINEAR to width x height"


def test_exported_artefact_carries_no_absolute_path(trained_tiny, tmp_path):
    net, _ = trained_tiny
    runs = str(tmp_path / "runs")
    out = tmp_path / "weights"
    export.export_model(net, str(out), training={"command": f"train --data {runs}/datasets/train",
                                                 "train_data": f"{runs}/datasets/train",
                                                 "checkpoint": f"{runs}/head/model.pt"})
    for name in ("manifest.json", "MODEL_CARD.md"):
        text = (out / name).read_text(encoding="utf-8")
        assert str(tmp_path) not in text, name
        assert ".../datasets/train" in text and ".../head/model.pt" in text, name
    state = torch.load(out / "model.pt", map_location="cpu", weights_only=False)
    assert str(tmp_path) not in json.dumps(state["config"])
