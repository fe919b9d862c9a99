"""bench/torch_forward.py --serve, the way detect-bench drives it: one answer line per frame line,
errors named on their line, the model loaded once."""

import os
import subprocess
import sys

import cv2
import numpy as np

from conftest import REPO_DIR
from cranepick_model import export

SCRIPT = os.path.join(REPO_DIR, "bench", "torch_forward.py")


def test_serve_answers_each_line(trained_tiny, tmp_path):
    net, _ = trained_tiny
    model = tmp_path / "tiny"
    export.export_model(net, str(model), training={"command": "test"}, metrics={"note": "test"})
    rng = np.random.default_rng(3)
    rgb = tmp_path / "rgb.png"
    depth = tmp_path / "depth.png"
    cv2.imwrite(str(rgb), rng.integers(0, 256, (240, 320, 3), dtype=np.uint8))
    cv2.imwrite(str(depth), rng.integers(2500, 3500, (240, 320), dtype=np.uint16))
    lines = [
        f"{rgb} {depth} 2",
        f"{rgb} {depth}",
        f"{rgb} {depth} two",
        f"{rgb} {depth} -1",
        f"{tmp_path / 'missing.png'} {depth} 1",
        f"{rgb} {depth} 0",
    ]
    done = subprocess.run(
        [sys.executable, SCRIPT, "--model", str(model), "--serve", "--threads", "1"],
        input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=300, check=True)
    answers = done.stdout.splitlines()
    assert len(answers) == len(lines), done.stdout + done.stderr
    figures = dict(word.split("=") for word in answers[0].split())
    assert list(figures) == ["forward_ms", "trunk_ms", "grasp_head_ms", "instance_ms", "instances"]
    assert figures["instances"] == "2"
    stages = [float(figures[k]) for k in ("trunk_ms", "grasp_head_ms", "instance_ms")]
    assert stages[0] > 0.0
    assert abs(float(figures["forward_ms"]) - sum(stages)) <= 0.15  # each printed to 0.1 ms
    assert answers[1] == f"error: stdin:2: expected '<rgb> <depth> <instances>', got '{rgb} {depth}'"
    assert answers[2] == "error: stdin:3: instances 'two' is not an integer"
    assert answers[3] == "error: stdin:4: instances -1 is negative"
    assert answers[4].startswith("error: ") and "missing.png" in answers[4]
    assert answers[5].startswith("forward_ms=") and answers[5].endswith(" instances=0")


def test_frames_and_serve_are_exclusive(tmp_path):
    done = subprocess.run([sys.executable, SCRIPT, "--model", str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    assert "give exactly one of --frames LIST and --serve" in done.stderr
