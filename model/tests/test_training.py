import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from conftest import MODEL_DIR, tiny_scenes
from cranepick_model import config, train

OVERFIT_FACTOR = 4.0


def _no_aug(cfg):
    return config.from_dict({**cfg, "train": {**cfg["train"], "rotation_deg": 0.0, "translate_px": 0.0}})


def test_tiny_model_overfits_a_few_scenes(tiny_cfg):
    """Total loss (mean of the last 10 iterations) falls at least 4x below the first iteration's
    within 200 iterations on 4 synthetic scenes. About 50 s on a quiet 2-core machine; the time is
    printed, not asserted (timings belong to benchmarks, and CI machines are shared)."""
    cfg = _no_aug(tiny_cfg)
    trainer = train.Trainer(cfg, tiny_scenes(4, seed=2), None, progress=False)
    t0 = time.time()
    first = trainer.step()["total"]
    last = [trainer.step()["total"] for _ in range(199)][-10:]
    print(f"overfit: 200 iterations in {time.time() - t0:.0f} s")
    assert first / np.mean(last) >= OVERFIT_FACTOR, (first, last)


def test_frozen_parts_keep_weights_and_statistics(tiny_cfg):
    """train.trainable: [instance_head] changes only the instance head; the trunk's weights and its
    batch-norm running statistics stay as they were."""
    cfg = _no_aug(config.from_dict({**tiny_cfg, "train": {**tiny_cfg["train"], "trainable": ["instance_head"]}}))
    trainer = train.Trainer(cfg, tiny_scenes(2, seed=3), None, progress=False)
    before = {k: v.clone() for k, v in trainer.net.state_dict().items()}
    for _ in range(3):
        trainer.step()
    after = trainer.net.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    assert changed, "nothing was trained"
    assert all(k.startswith("instance_head.") for k in changed), sorted(changed)[:5]
    assert any(k.startswith("instance_head.") and k.endswith("weight") for k in changed)


def test_init_from_grows_input_channels_with_zeros(tiny_cfg):
    """Weights saved without the axis maps load into a network with them: the old reduction weights
    fill the leading input channels, the new ones start at zero, so the outputs do not change."""
    without = config.from_dict({**tiny_cfg, "instance": {**tiny_cfg["instance"], "axis_maps": False}})
    old = train.Trainer(without, tiny_scenes(1), None, progress=False).net.eval()
    new = train.Trainer(tiny_cfg, tiny_scenes(1), None, progress=False).net.eval()
    train.load_expanding(new, old.state_dict())
    w_old, w_new = old.instance_head.reduce.weight, new.instance_head.reduce.weight
    assert w_new.shape[1] == w_old.shape[1] + 2
    assert torch.equal(w_new[:, : w_old.shape[1]], w_old) and not w_new[:, w_old.shape[1]:].any()
    seg = torch.randn(1, w_old.shape[1] - 4, 24, 32)
    maps, desc = torch.rand(1, 4, 24, 32), torch.randn(1, seg.shape[1], 1, 1)
    with torch.no_grad():
        before = old.instance_head(seg, maps, desc)
        after = new.instance_head(seg, torch.cat([maps, torch.rand(1, 2, 24, 32)], 1), desc)
    torch.testing.assert_close(before, after)
    with pytest.raises(RuntimeError):
        train.load_expanding(old, new.state_dict())  # fewer channels than saved: refused


def test_init_from_with_fresh_head_loads_the_trunk_only(tiny_cfg):
    """--fresh instance_head: a head of another CoordConv variant (other input channels) starts from
    its own initialisation while every other part takes the saved weights."""
    other = config.from_dict({**tiny_cfg, "instance": {**tiny_cfg["instance"], "coordconv": "rel"}})
    saved = train.Trainer(tiny_cfg, tiny_scenes(1), None, progress=False).net.state_dict()
    saved = {k: v + 1.0 if v.is_floating_point() else v for k, v in saved.items()}  # unlike any init
    new = train.Trainer(other, tiny_scenes(1), None, progress=False).net
    init = {k: v.clone() for k, v in new.state_dict().items()}
    with pytest.raises(RuntimeError, match="instance_head"):
        train.load_expanding(new, saved)  # the head's shapes differ: refused without --fresh ...
    assert all(torch.equal(v, init[k]) for k, v in new.state_dict().items())  # ... and nothing loaded
    train.load_expanding(new, saved, fresh=("instance_head",))
    for key, value in new.state_dict().items():
        expected = init[key] if key.startswith("instance_head.") else saved[key]
        assert torch.equal(value, expected), key
    with pytest.raises(ValueError, match="trunk"):
        train.load_expanding(new, saved, fresh=("trunk",))


def test_trainable_names_are_checked():
    with pytest.raises(config.ConfigError, match="train.trainable"):
        config.validate(config.from_dict({"train": {"trainable": ["trunk"]}}), "x.yaml")


def test_learning_rate_schedule():
    tr = config.from_dict({"train": {"lr": 0.1, "warmup_iters": 10, "warmup_factor": 0.01, "iterations": 110}})["train"]
    assert train.learning_rate(tr, 0) == pytest.approx(0.001)
    assert train.learning_rate(tr, 5) == pytest.approx(0.1 * (0.01 * 0.5 + 0.5))
    assert train.learning_rate(tr, 10) == pytest.approx(0.1)
    assert train.learning_rate(tr, 60) == pytest.approx(0.05)
    assert train.learning_rate(tr, 110) == pytest.approx(0.0, abs=1e-12)
    step = dict(tr, schedule="step", warmup_iters=0)
    assert [train.learning_rate(step, i) for i in (0, 74, 98)] == pytest.approx([0.1, 0.01, 0.001])


def test_batches_cover_each_epoch():
    seen = [i for it in range(5) for i in train.batch_indices(10, 2, seed=1, iteration=it)]
    assert sorted(seen) == list(range(10))
    assert train.batch_indices(10, 2, 1, 3) == train.batch_indices(10, 2, 1, 3)
    assert len(train.batch_indices(1, 4, 0, 0)) == 4


def test_resume_continues_exactly(tiny_cfg, tmp_path):
    cfg = config.from_dict({**tiny_cfg, "train": {**tiny_cfg["train"], "checkpoint_every": 2, "log_every": 1}})
    scenes = tiny_scenes(3, seed=5)
    straight = train.Trainer(cfg, scenes, str(tmp_path / "a"), progress=False)
    straight.run(4)
    first = train.Trainer(cfg, scenes, str(tmp_path / "b"), progress=False)
    first.run(2)
    resumed = train.Trainer(cfg, scenes, str(tmp_path / "b"), progress=False)
    assert resumed.resume() and resumed.iteration == 2
    resumed.run(4)
    for (name, a), b in zip(straight.net.state_dict().items(), resumed.net.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), atol=1e-5), name
    assert os.path.isfile(tmp_path / "b" / "losses.png")
    records = [json.loads(line) for line in open(tmp_path / "b" / "losses.jsonl")]
    assert [r["iteration"] for r in records] == [1, 2, 3, 4]
    assert "images_per_s" in records[0] and "inst" in records[0]
    assert "iteration=4" in open(tmp_path / "b" / "train.log").read()


def _run(*args):
    return subprocess.run([sys.executable, "-m", "cranepick_model.train", *args], cwd=MODEL_DIR,
                          capture_output=True, text=True, timeout=120)


def test_cli_reports_bad_config(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("backbone: {depth: 7}\n")
    r = _run("--config", str(bad), "--data", str(tmp_path), "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and "backbone.depth" in r.stderr and "bad.yaml" in r.stderr
    r = _run("--config", "configs/tiny.yaml", "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and "no dataset" in r.stderr
