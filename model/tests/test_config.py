import pytest

from cranepick_model import config


def test_defaults_validate():
    cfg = config.from_dict({})
    assert cfg["backbone"]["depth"] == 18
    assert cfg["instance"]["coordconv"] == "rel+ddist+f25d"
    assert cfg["loss"]["lambda_sem"] == 0.7


def test_override_merges_key_by_key():
    cfg = config.from_dict({"backbone": {"depth": 101}})
    assert cfg["backbone"]["depth"] == 101 and cfg["backbone"]["fpn_channels"] == config.DEFAULTS["backbone"]["fpn_channels"]


@pytest.mark.parametrize("override, key", [
    ({"backbone": {"depht": 18}}, "backbone.depht"),
    ({"backbone": {"depth": 19}}, "backbone.depth"),
    ({"input": {"width": 100}}, "input.width"),
    ({"instance": {"coordconv": "xyz"}}, "instance.coordconv"),
    ({"train": {"lr": "fast"}}, "train.lr"),
    ({"train": {"batch_size": 2.5}}, "train.batch_size"),
    ({"anchors": {"sizes": [[8], [16]]}}, "anchors.sizes"),
    ({"rpn": {"bg_iou": 0.9}}, "rpn.bg_iou"),
    ({"instance": {"depth_min_m": 4.0}}, "instance.depth_max_m"),
])
def test_bad_values_name_the_key(override, key):
    with pytest.raises(config.ConfigError, match=key.replace(".", r"\.")):
        config.from_dict(override, "cfg.yaml")


def test_load_names_the_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("train: {lr: -1}\n")
    with pytest.raises(config.ConfigError, match=r"bad\.yaml.*train\.lr"):
        config.load(p)
    p.write_text("train: [unclosed\n")
    with pytest.raises(config.ConfigError, match="not valid YAML"):
        config.load(p)
    with pytest.raises(config.ConfigError, match="not found"):
        config.load(tmp_path / "missing.yaml")
    p.write_text("- a list\n")
    with pytest.raises(config.ConfigError, match="mapping"):
        config.load(p)


def test_shipped_configs_load():
    import os

    from conftest import MODEL_DIR

    for name in os.listdir(os.path.join(MODEL_DIR, "configs")):
        config.load(os.path.join(MODEL_DIR, "configs", name))
