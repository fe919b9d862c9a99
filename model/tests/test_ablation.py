import json
import os
import subprocess

import pytest
import torch

from conftest import REPO_DIR, tiny_scenes
from cranepick_model import ablation, config, train

CRANE_SIM = os.path.join(REPO_DIR, "build", "bin", "crane-sim")


def test_variant_config_changes_the_coordconv_alone(tiny_cfg):
    cfg = ablation.variant_config(tiny_cfg, "rel+hha")
    assert cfg["instance"]["coordconv"] == "rel+hha"
    assert {k: v for k, v in cfg["instance"].items() if k != "coordconv"} == \
           {k: v for k, v in tiny_cfg["instance"].items() if k != "coordconv"}
    assert cfg["train"] == tiny_cfg["train"] and cfg["backbone"] == tiny_cfg["backbone"]
    with pytest.raises(config.ConfigError, match="rel\\+xyz"):
        ablation.variant_config(tiny_cfg, "rel+xyz")


@pytest.mark.skipif(not os.access(CRANE_SIM, os.X_OK), reason="crane-sim is not built")
def test_two_variants_train_on_one_trunk_and_make_the_table(tiny_cfg, tmp_path):
    """The driver end to end on a tiny network and three crane-sim scenes: each variant's head is
    trained anew on the init's trunk (trunk bit for bit unchanged, head unlike the init's), each is
    evaluated, the table has one row per variant, and a second call runs nothing again."""
    data = tmp_path / "ds"
    subprocess.run([CRANE_SIM, "dataset", "--out", str(data), "--scenes", "3", "--seed", "5",
                    "--min-logs", "3", "--max-logs", "5",
                    "--camera", os.path.join(REPO_DIR, "deploy", "config", "camera.yaml"),
                    "--sequencer", os.path.join(REPO_DIR, "deploy", "config", "sequencer.yaml")],
                   check=True, capture_output=True, timeout=300)
    base = config.from_dict({**tiny_cfg, "train": {**tiny_cfg["train"], "iterations": 2, "threads": 1,
                                                   "checkpoint_every": 1, "log_every": 1,
                                                   "trainable": ["instance_head"]}})
    config.dump(base, tmp_path / "base.yaml")
    init = train.Trainer(base, tiny_scenes(1), None, progress=False)
    init.save_model(str(tmp_path / "init.pt"))
    out = tmp_path / "abl"
    argv = ["--config", str(tmp_path / "base.yaml"), "--init-from", str(tmp_path / "init.pt"), "--data", str(data),
            "--heldout", str(data), "--split", "training_0", "--limit", "1", "--out", str(out), "--variants", "none", "rel+ddist"]
    assert ablation.main(argv) == 0
    saved = init.net.state_dict()
    for variant in ("none", "rel+ddist"):
        model = torch.load(out / ablation.run_name(variant) / "model.pt", map_location="cpu")
        assert model["config"]["instance"]["coordconv"] == variant
        for key, value in model["model"].items():
            if not key.startswith("instance_head."):
                assert torch.equal(value, saved[key]), (variant, key)
        reduce = model["model"]["instance_head.reduce.weight"]
        assert reduce.shape != saved["instance_head.reduce.weight"].shape or \
            not torch.equal(reduce, saved["instance_head.reduce.weight"])
    with open(out / "ablation.json", encoding="utf-8") as f:
        rows = json.load(f)["rows"]
    assert [r["variant"] for r in rows] == ["none", "rel+ddist"]
    assert [r["channels"] for r in rows] == [0, 3]
    assert all(0.0 <= r["inst_iou"] <= 1.0 and r["iterations"] == 2 and r["images"] == 1 for r in rows)
    table = (out / "ablation.md").read_text(encoding="utf-8")
    assert table.count("\n| `") == 2 and "| 83.01 |" in table  # the paper's figure beside the none row
    logs = {v: (out / ablation.run_name(v) / "ablation.log").read_text(encoding="utf-8") for v in ("none", "rel+ddist")}
    assert ablation.main(argv) == 0
    for variant, text in logs.items():
        assert (out / ablation.run_name(variant) / "ablation.log").read_text(encoding="utf-8") == text


def test_refuses_a_missing_init(tmp_path, capsys):
    assert ablation.main(["--config", os.path.join(REPO_DIR, "model", "configs", "ablation.yaml"),
                          "--init-from", str(tmp_path / "none.pt"), "--data", str(tmp_path),
                          "--heldout", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "--init-from" in capsys.readouterr().err
