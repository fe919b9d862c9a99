"""The grasp re-ranking (rerank.py) on a drawn depth whose answers are worked out by hand (the C++
twin, detection/grasp_rerank.cc, is checked on the same drawing: tests/detection/grasp_rerank_test.cc)."""

import json
import math

import numpy as np
import pytest

from cranepick_model import refine, rerank


def drawn():
    """Ground at 2.0 m; the log, rows 40-60, at 1.8 m; a neighbour below it, rows 62 on, at 1.75 m."""
    depth = np.full((120, 100), 2.0, np.float32)
    depth[40:61] = 1.8
    depth[62:] = 1.75
    return depth


def test_the_jaws_beside_the_log_read_the_depth_there():
    grasp = np.array([[50.0, 50.0, 30.0, 10.0, 90.0]])  # closing along -y: jaws above and below
    f = rerank.features(grasp, np.array([0.75]), drawn(), rerank.DEFAULTS)[0]
    assert f.shape == (rerank.feature_count(rerank.DEFAULTS),) == (10,)
    assert f[0] == pytest.approx(0.75)
    assert np.allclose(f[1:9:2], -0.5, atol=1e-6)  # below: the neighbour, 0.05 m above the top
    assert np.allclose(f[2:9:2], 1.0, atol=1e-6)   # above: ground 0.2 m below it, clipped
    assert f[9] == 0.0
    section = rerank.section_of(rerank.DEFAULTS, np.array([1.0, 0.5, 0.25] + [0.0] * 6 + [-2.0]), 0.125, {})
    assert rerank.scores_of(section, grasp, np.array([0.75]), drawn())[0] == pytest.approx(0.875, abs=1e-6)
    assert json.loads(json.dumps(section)) == section  # what the manifest carries


def test_no_depth_at_the_centre_reads_zero_beside_it():
    depth = drawn()
    depth[45:56, 45:56] = np.nan
    f = rerank.features(np.array([[50.0, 50.0, 30.0, 10.0, 90.0]]), np.array([0.5]), depth, rerank.DEFAULTS)[0]
    assert np.all(f[1:9] == 0.0) and f[9] == 1.0
    edge = rerank.features(np.array([[5.0, 50.0, 30.0, 10.0, 0.0]]), np.array([0.5]), drawn(), rerank.DEFAULTS)[0]
    assert edge[1] == pytest.approx(0.0, abs=1e-6)  # the jaw beyond the image reads no depth
    assert math.isnan(refine.centre_depth(drawn(), -13.0, 50.0, 2))


def test_fit_weights_finds_the_feature_that_separates():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((400, 3)).astype(np.float32)
    y = (x[:, 1] > 0).astype(np.float32)
    w, b = rerank.fit_weights(x, y)
    assert w[1] > 3 * max(abs(w[0]), abs(w[2]))
    assert ((x @ w + b > 0) == (y > 0)).mean() > 0.97


def test_write_into_keeps_the_rest_of_the_manifest(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "cranepick-model/1", "rerank": {"old": 1}}))
    section = rerank.section_of(rerank.DEFAULTS, np.zeros(10), 0.0, {"scenes": 1})
    rerank.write_into(str(tmp_path), section)
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert m["format"] == "cranepick-model/1" and m["rerank"] == section
    assert str(tmp_path) not in json.dumps(m)


def test_rerank_train_refuses_what_it_cannot_fit(tmp_path, capsys):
    from cranepick_model import rerank_train

    assert rerank_train.main(["fit", "--weights", str(tmp_path), "--data", str(tmp_path), "--scenes", "0"]) == 2
    assert "--scenes must be at least 1" in capsys.readouterr().err
    assert rerank_train.main(["fit", "--weights", str(tmp_path / "none"), "--data", str(tmp_path)]) == 2
    assert "rerank_train:" in capsys.readouterr().err


def test_labels_are_the_jaccard_criterion_on_the_log_under_each_candidate():
    inst = np.zeros((100, 100), np.int32)
    inst[40:60, 10:90] = 1
    gt = np.array([[50.0, 50.0, 20.0, 10.0, 90.0]])
    pred = np.array([[50.0, 50.0, 20.0, 10.0, 92.0],   # on the log, matches
                     [80.0, 50.0, 20.0, 10.0, 90.0],   # on the log, no label there
                     [50.0, 10.0, 20.0, 10.0, 90.0]])  # on the ground
    assert list(rerank.labels(pred, gt, inst)) == [1.0, 0.0, 0.0]
