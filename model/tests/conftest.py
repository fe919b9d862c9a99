import os
import sys

import numpy as np
import pytest
import torch

MODEL_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPO_DIR = os.path.dirname(MODEL_DIR)
sys.path.insert(0, MODEL_DIR)
torch.set_num_threads(2)

from cranepick_model import config, synthetic  # noqa: E402


@pytest.fixture(scope="session")
def tiny_cfg():
    return config.load(os.path.join(MODEL_DIR, "configs", "tiny.yaml"))


def tiny_scenes(count, seed=0, num_logs=4):
    rng = np.random.default_rng(seed)
    return [synthetic.synthetic_scene(rng, width=256, height=192, num_logs=num_logs, name=f"s{i}") for i in range(count)]


@pytest.fixture(scope="session")
def trained_tiny(tiny_cfg):
    """A tiny network trained briefly on four synthetic scenes (shared by export and runtime tests)."""
    from cranepick_model import train

    cfg = config.from_dict({**tiny_cfg, "train": {**tiny_cfg["train"], "rotation_deg": 0.0, "translate_px": 0.0}})
    scenes = tiny_scenes(4, seed=11)
    trainer = train.Trainer(cfg, scenes, None, progress=False)
    trainer.run(120)
    return trainer.net.eval(), scenes
