"""The mask refiner (refine.py, train_refine.py) on drawn scenes whose right mask is known."""

import cv2
import numpy as np
import pytest
import torch

from cranepick_model import refine, runtime, train_refine


def drawn_scene(h=96, w=128):
    """A bright log (a rotated bar) on dark ground, its depth 0.1 m above the ground; the coarse
    logits (stride 4) of a mask two pixels too thin on each side, as the instance head's are."""
    instances = np.zeros((h, w), np.int32)
    box = cv2.boxPoints(((64.0, 48.0), (90.0, 18.0), 20.0)).astype(np.int32)
    cv2.fillPoly(instances, [box], 1)
    rgb = np.full((h, w, 3), 40, np.uint8)
    rgb[instances == 1] = (90, 150, 200)
    depth = np.where(instances == 1, 1.6, 1.7).astype(np.float32)
    thin = cv2.erode((instances == 1).astype(np.uint8), np.ones((5, 5), np.uint8))
    coarse = cv2.resize(thin.astype(np.float32) * 8 - 4, (w // 4, h // 4), interpolation=cv2.INTER_AREA)
    grasp = np.array([64.0, 48.0, 30.0, 12.0, 70.0], np.float32)
    return {"rgb": rgb, "depth": depth, "instances": instances}, coarse, grasp


def frame_inputs(item, refiner):
    h, w = item["rgb"].shape[:2]
    image = torch.from_numpy((item["rgb"].astype(np.float32) / 255.0 - 0.5).transpose(2, 0, 1).copy())[None]
    depth = torch.from_numpy(refine.depth_channels(item["depth"], 1.0, 2.0))[None]
    seg = torch.zeros(1, refiner.cfg["seg_channels"], h // 4, w // 4)
    return image, depth, seg


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_band_points_cover_the_grown_mask():
    coarse = np.full((40, 40), -1.0, np.float32)
    coarse[10:20, 10:30] = 1.0
    rows, cols = refine.band_points(coarse, 3)
    assert len(rows) > 10 * 20
    assert rows.min() == 7 and rows.max() == 22 and cols.min() == 7 and cols.max() == 32
    assert len(refine.band_points(np.full((8, 8), -1.0, np.float32), 3)[0]) == 0


def test_untrained_refiner_keeps_the_coarse_mask():
    item, coarse, grasp = drawn_scene()
    refiner = refine.Refiner()
    image, depth, seg = frame_inputs(item, refiner)
    runner = refine.TorchRefiner(refiner)
    state = runner.frame(image.numpy(), item["depth"], seg.numpy())
    got = runner.mask(state, coarse, grasp, item["rgb"], item["depth"])
    want = refine.coarse_at_camera(coarse, item["rgb"].shape[:2]) > 0
    assert np.array_equal(got, want)


def test_raw_features_name_depth_relative_to_the_grasp():
    item, _, grasp = drawn_scene()
    rows, cols = np.array([48, 5]), np.array([64, 5])
    raw = refine.raw_point_features(item["rgb"], item["depth"], rows, cols, grasp, refine.Refiner().cfg)
    assert raw.shape == (2, refine.RAW_CHANNELS)
    assert raw[0, 3] == pytest.approx(0.0)          # on the log: the grasp centre's depth
    assert raw[1, 3] == pytest.approx(1.0, abs=1e-5)  # the ground: 0.1 m (1 dm) farther
    assert raw[1, 4] == 1.0                          # has depth


def test_trained_refiner_recovers_the_thin_edge():
    """The coarse mask misses two pixels along each side of the log; a few hundred steps on the
    scene's points let the refiner find the colour and depth edge (the right mask is the drawn
    one)."""
    torch.manual_seed(0)
    item, coarse, grasp = drawn_scene()
    refiner = refine.Refiner()
    opt = torch.optim.Adam(refiner.parameters(), lr=3e-3)
    image, depth, seg = frame_inputs(item, refiner)
    logits, grasps, ids = coarse[None], grasp[None], np.array([1])
    rng = np.random.default_rng(0)
    for _ in range(150):
        fine, context = refiner.features(image, depth, seg)
        loss, count, _ = train_refine.masks_loss(refiner, fine[0], context[0], item, logits, grasps, ids, rng, 1, 1024)
        assert count == 1
        opt.zero_grad()
        loss.backward()
        opt.step()
    runner = refine.TorchRefiner(refiner)
    state = runner.frame(image.numpy(), item["depth"], seg.numpy())
    refined = runner.mask(state, coarse, grasp, item["rgb"], item["depth"])
    truth = item["instances"] == 1
    before = iou(refine.coarse_at_camera(coarse, truth.shape) > 0, truth)
    after = iou(refined, truth)
    assert before < 0.85
    assert after > 0.95 and after > before + 0.1


def test_load_refuses_a_file_that_is_not_a_refiner(tmp_path):
    path = tmp_path / "x.pt"
    torch.save({"model": {}}, path)
    with pytest.raises(ValueError, match="not a refiner checkpoint"):
        refine.load(str(path))


def test_exported_graphs_match_pytorch_in_opencv():
    """refine_export: both graphs in OpenCV DNN against the PyTorch modules, on random weights (the
    point head's last layer too, which a fresh refiner starts at zero), the MLP at several point
    counts."""
    from cranepick_model import refine_export

    torch.manual_seed(3)
    refiner = refine.Refiner()
    torch.nn.init.normal_(refiner.head.mlp[-1].weight, std=0.5)
    graphs = refine_export.export_refiner(refiner, input_hw=(96, 128))
    diffs = refine_export.parity(refiner, graphs, input_hw=(96, 128))
    assert set(diffs) == {"fine", "context", "logit_delta"}
    assert max(diffs.values()) < 1e-4, diffs


def test_refine_export_command_checks_parity_and_prints_its_timings(tmp_path, capsys):
    from cranepick_model import refine_export

    path = tmp_path / "refiner.pt"
    refine.save(refine.Refiner(), str(path))
    assert refine_export.main(["--refiner", str(path), "--points", "100", "--masks", "3",
                               "--out", str(tmp_path / "graphs")]) == 0
    out = capsys.readouterr().out
    assert "refine_export: parity fine=" in out
    assert "points_ms=" in out and "(N=100)" in out and "masks=3" in out
    assert sorted(p.name for p in (tmp_path / "graphs").iterdir()) == ["refine_features.onnx", "refine_points.onnx"]
    assert refine_export.main(["--refiner", str(tmp_path / "missing.pt")]) == 2


def test_onnx_refiner_in_a_weights_folder_matches_the_torch_refiner(tmp_path):
    """refine_export --into: the two graphs and the manifest's refiner section, which
    OnnxRefiner (what infer, evaluate and, in C++, graspd run) reads back; its masks are the
    PyTorch refiner's on a drawn scene, with a point head whose corrections are not zero."""
    import json

    from cranepick_model import refine_export

    torch.manual_seed(5)
    refiner = refine.Refiner()
    torch.nn.init.normal_(refiner.head.mlp[-1].weight, std=0.3)
    item, coarse, grasp = drawn_scene()
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "cranepick-model/1", "input": {}}))
    graphs = refine_export.export_refiner(refiner, input_hw=(96, 128))
    section = refine_export.manifest_section(refiner, (96, 128), {"iterations": 0})
    refine_export.write_into(str(tmp_path), graphs, section)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["format"] == "cranepick-model/1"  # the rest is kept
    assert manifest["refiner"]["points"]["inputs"]["point_features"] == [1, refine.point_channels(refiner.cfg), -1, 1]
    assert str(tmp_path) not in json.dumps(manifest)  # no path of this machine in the artefact
    image, depth, seg = frame_inputs(item, refiner)
    seg = torch.randn(seg.shape, generator=torch.Generator().manual_seed(1))
    torch_runner = refine.TorchRefiner(refiner)
    onnx_runner = runtime.OnnxRefiner(str(tmp_path), manifest["refiner"])
    want = torch_runner.mask(torch_runner.frame(image.numpy(), item["depth"], seg.numpy()), coarse, grasp,
                             item["rgb"], item["depth"])
    got = onnx_runner.mask(onnx_runner.frame(image.numpy(), item["depth"], seg.numpy()), coarse, grasp,
                           item["rgb"], item["depth"])
    coarse_mask = refine.coarse_at_camera(coarse, item["rgb"].shape[:2]) > 0
    assert not np.array_equal(want, coarse_mask)  # the head does change the mask
    assert (want != got).sum() <= 2, (want != got).sum()
    (tmp_path / "refine_points.onnx").unlink()
    with pytest.raises(FileNotFoundError, match="refine_points.onnx: graph file named in manifest.json is missing"):
        runtime.OnnxRefiner(str(tmp_path), manifest["refiner"])


def test_a_refiner_fed_from_the_camera_image_stays_in_python(tmp_path, capsys):
    """fine_input "camera" (the experiment of 2026-12-23): the runtime gives it the camera image
    normalised as the network's input and the depth as it came; refine_export times it but writes
    no graphs of it, since the C++ runtime feeds the network's input; an unknown kind is refused by
    name; a checkpoint of one kind is not resumed as the other."""
    from cranepick_model import refine_export

    item, _, _ = drawn_scene()
    inp = {"mean": [0.4, 0.5, 0.6], "std": [0.2, 0.25, 0.3], "width": 64, "height": 48}
    blob, depth = runtime.refine_camera_input(inp, item["rgb"], item["depth"])
    assert blob.shape == (1, 3, 96, 128) and depth.shape == (96, 128)
    assert np.array_equal(blob[0], runtime.data.normalise_image(item["rgb"], inp["mean"], inp["std"]))

    path = tmp_path / "camera.pt"
    refine.save(refine.Refiner({"fine_input": "camera"}), str(path))
    assert refine.load(str(path)).cfg["fine_input"] == "camera"
    assert refine_export.main(["--refiner", str(path), "--into", str(tmp_path)]) == 2
    assert "camera image" in capsys.readouterr().err
    assert refine_export.main(["--refiner", str(path), "--points", "50", "--masks", "2"]) == 0
    assert "features_ms=" in capsys.readouterr().out
    with pytest.raises(ValueError, match="fine_input must be one of"):
        refine.Refiner({"fine_input": "stereo"})

    run = tmp_path / "run"
    run.mkdir()
    (run / "cache.json").write_text('{"input": {}}')
    torch.save({"model": {}, "optimizer": {}, "iteration": 5, "cfg": dict(refine.DEFAULTS, fine_input="camera")},
               run / "refiner-checkpoint.pt")
    with pytest.raises(ValueError, match="resume with the same --fine-input"):
        train_refine.train(str(tmp_path), "training_0", str(run), 10, 1, 16, 1e-3, True, 1, False, "network")


def drawn_foreground(item):
    """The coarse foreground logits (stride 4) of the drawn scene's log, two pixels too thin on each
    side, as the segmentation head's are."""
    h, w = item["instances"].shape
    thin = cv2.erode((item["instances"] > 0).astype(np.uint8), np.ones((5, 5), np.uint8))
    return cv2.resize(thin.astype(np.float32) * 6 - 3, (w // 4, h // 4), interpolation=cv2.INTER_AREA)


def test_foreground_points_are_the_uncertain_pixels():
    coarse = np.array([[-5.0, -3.9, 0.0], [3.9, 4.0, 7.0]], np.float32)
    rows, cols = refine.fg_points(coarse, 4.0)
    assert list(zip(rows, cols)) == [(0, 1), (0, 2), (1, 0)]
    item, _, _ = drawn_scene()
    raw = refine.fg_raw_point_features(item["rgb"], item["depth"], np.array([48, 5]), np.array([64, 5]),
                                       refine.Refiner().cfg)
    assert raw.shape == (2, refine.FG_RAW_CHANNELS)
    assert raw[0, 3] == pytest.approx(0.6) and raw[1, 3] == pytest.approx(0.7)  # (z - 1) / (2 - 1)
    assert raw[0, 4] == 1.0


def test_a_refiner_without_a_foreground_head_loads_and_has_none(tmp_path):
    """Refiners trained before the foreground head (the shipped one's checkpoint) load as they were."""
    path = tmp_path / "refiner.pt"
    old = refine.Refiner()
    state = {"cfg": {k: v for k, v in old.cfg.items() if not k.startswith("fg") and k != "foreground"},
             "model": old.state_dict()}
    torch.save(state, path)
    loaded = refine.load(str(path))
    assert not hasattr(loaded, "fg_head") and not refine.TorchRefiner(loaded).has_foreground


def test_trained_foreground_head_recovers_the_thin_edge():
    """The coarse foreground misses two pixels along each side of the log; the foreground head, on a
    refiner's frozen (here untrained) maps, learns the colour and depth edge from the scene's points."""
    torch.manual_seed(0)
    item, _, _ = drawn_scene()
    fg = drawn_foreground(item)
    refiner = refine.Refiner({"foreground": True})
    opt = torch.optim.Adam(refiner.fg_head.parameters(), lr=3e-3)
    image, depth, seg = frame_inputs(item, refiner)
    with torch.no_grad():
        fine, context = refiner.features(image, depth, seg)
    rng = np.random.default_rng(0)
    for _ in range(200):
        loss, stats = train_refine.foreground_loss(refiner, fine[0], context[0], item, fg, rng, 2048)
        assert stats[2] > 0
        opt.zero_grad()
        loss.backward()
        opt.step()
    runner = refine.TorchRefiner(refiner)
    state = runner.frame(image.numpy(), item["depth"], seg.numpy())
    coarse = refine.coarse_at_camera(fg, item["rgb"].shape[:2])
    refined = runner.foreground(state, coarse, item["rgb"], item["depth"])
    truth = item["instances"] > 0
    before, after = iou(coarse > 0, truth), iou(refined, truth)
    assert before < 0.85
    assert after > 0.95 and after > before + 0.1


def test_a_foreground_head_exports_and_runs_in_the_weights_folder(tmp_path):
    """refine_export: the third graph, parity-checked; --into writes it and the manifest's
    refiner.foreground, which OnnxRefiner and the pipeline read back; the foreground it gives is
    the PyTorch head's. A refiner without the head, written into the same folder, removes it."""
    import json

    from cranepick_model import refine_export

    torch.manual_seed(7)
    refiner = refine.Refiner({"foreground": True})
    torch.nn.init.normal_(refiner.fg_head.mlp[-1].weight, std=0.3)
    graphs = refine_export.export_refiner(refiner, input_hw=(96, 128))
    assert "refine_foreground.onnx" in graphs
    diffs = refine_export.parity(refiner, graphs, input_hw=(96, 128))
    assert "fg_logit_delta" in diffs and max(diffs.values()) < 1e-4, diffs
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "cranepick-model/1", "input": {}}))
    refine_export.write_into(str(tmp_path), graphs, refine_export.manifest_section(refiner, (96, 128), {}))
    section = json.loads((tmp_path / "manifest.json").read_text())["refiner"]
    assert section["foreground"]["inputs"]["point_features"] == [1, refine.fg_point_channels(refiner.cfg), -1, 1]
    assert section["foreground"]["max_abs_logit"] == refiner.cfg["fg_max_abs_logit"]
    item, _, _ = drawn_scene()
    image, depth, seg = frame_inputs(item, refiner)
    coarse = refine.coarse_at_camera(drawn_foreground(item), item["rgb"].shape[:2])
    torch_runner = refine.TorchRefiner(refiner)
    onnx_runner = runtime.OnnxRefiner(str(tmp_path), section)
    assert onnx_runner.has_foreground
    want = torch_runner.foreground(torch_runner.frame(image.numpy(), item["depth"], seg.numpy()), coarse,
                                   item["rgb"], item["depth"])
    got = onnx_runner.foreground(onnx_runner.frame(image.numpy(), item["depth"], seg.numpy()), coarse,
                                 item["rgb"], item["depth"])
    assert not np.array_equal(want, coarse > 0)  # the head does change it
    assert (want != got).sum() <= 2, (want != got).sum()
    plain = refine.Refiner()
    refine_export.write_into(str(tmp_path), refine_export.export_refiner(plain, input_hw=(96, 128)),
                             refine_export.manifest_section(plain, (96, 128), {}))
    assert not (tmp_path / "refine_foreground.onnx").exists()
    assert "foreground" not in json.loads((tmp_path / "manifest.json").read_text())["refiner"]
    assert not runtime.OnnxRefiner(str(tmp_path), json.loads((tmp_path / "manifest.json").read_text())["refiner"]).has_foreground


def test_train_fg_refuses_a_checkpoint_of_another_refiner(tmp_path, capsys):
    """train-fg keeps the refiner it was given: a resume on another one's maps is refused by name,
    and a cache written before the head (no foreground logits) is named, not trained on."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "cache.json").write_text('{"input": {}}')
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    refine.save(refine.Refiner(), str(a))
    torch.manual_seed(1)
    refine.save(refine.Refiner(), str(b), iterations=1)
    torch.save({"fg_head": {}, "optimizer": {}, "iteration": 5, "base_sha256": train_refine.file_digest(str(a)),
                "cfg": {"fg_hidden": 32, "fg_patch_px": 0}}, out / "refiner-fg-checkpoint.pt")
    assert train_refine.main(["train-fg", "--refiner", str(b), "--data", str(tmp_path), "--out", str(out),
                              "--resume", "--no-progress"]) == 2
    assert "trained on another refiner than" in capsys.readouterr().err
    assert train_refine.main(["train-fg", "--refiner", str(a), "--data", str(tmp_path), "--out", str(out),
                              "--resume", "--no-progress", "--patch-px", "2"]) == 2
    assert "resume with the same settings" in capsys.readouterr().err
    with_head = tmp_path / "fg.pt"
    refine.save(refine.Refiner({"foreground": True}), str(with_head))
    with pytest.raises(ValueError, match="already has a foreground head"):
        train_refine.train_foreground(str(tmp_path), "training_0", str(out), str(with_head), 1, 1, 16, 1e-3,
                                      False, 0, False)


def test_foreground_patch_features_take_the_pixels_about_the_point():
    """fg_patch_px d: the raw features of the 3x3 pixels d apart, row by row, clamped at the edge."""
    item, _, _ = drawn_scene()
    cfg = dict(refine.Refiner().cfg, fg_patch_px=2)
    assert refine.fg_point_channels(cfg) == 1 + 16 + 16 + 9 * refine.FG_RAW_CHANNELS
    rows, cols = np.array([48, 0]), np.array([64, 0])
    raw = refine.fg_raw_point_features(item["rgb"], item["depth"], rows, cols, cfg)
    one = dict(cfg, fg_patch_px=0)
    assert raw.shape == (2, 9 * refine.FG_RAW_CHANNELS)
    for k, (dy, dx) in enumerate(refine.fg_offsets(cfg)):
        r, c = np.clip(rows + dy, 0, 95), np.clip(cols + dx, 0, 127)
        want = refine.fg_raw_point_features(item["rgb"], item["depth"], r, c, one)
        assert np.array_equal(raw[:, 5 * k:5 * k + 5], want)
    assert np.array_equal(raw[:, 20:25], refine.fg_raw_point_features(item["rgb"], item["depth"], rows, cols, one))


def test_a_patch_foreground_head_stays_in_python(tmp_path, capsys):
    """fg_patch_px > 0 (an experiment): refine_export checks its parity but does not write it, the C++
    runtime gathering only the point's own pixel."""
    from cranepick_model import refine_export

    path = tmp_path / "refiner.pt"
    refine.save(refine.Refiner({"foreground": True, "fg_patch_px": 2}), str(path))
    assert refine_export.main(["--refiner", str(path), "--out", str(tmp_path / "g"), "--points", "10"]) == 2
    assert "3x3 raw patches" in capsys.readouterr().err and not (tmp_path / "g").exists()
    assert refine_export.main(["--refiner", str(path), "--points", "10", "--fg-points", "10"]) == 0


def test_a_cached_scene_without_foreground_logits_is_cached_again(tmp_path):
    """Caches written before the foreground head lack ``fg``: `cache` counts those scenes as not cached."""
    old, new = str(tmp_path / "00000.npz"), str(tmp_path / "00001.npz")
    arrays = {k: np.zeros(1, np.float16) for k in ("logits", "grasps", "ids", "seg")}
    np.savez(old, **arrays)
    np.savez(new, fg=np.zeros(1, np.float16), **arrays)
    assert not train_refine.cached(old)
    assert train_refine.cached(new)
    assert not train_refine.cached(str(tmp_path / "00002.npz"))
