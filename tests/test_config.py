import pytest

from pavrl.config import build_dataclass
from pavrl.envs import LocalizationConfig, RadioConfig


def test_nested_options_build_strictly():
    config = build_dataclass(LocalizationConfig, {"max_steps": 10, "radio": {"bandwidth_hz": 2e6}})
    assert config.max_steps == 10 and config.radio.bandwidth_hz == 2e6
    assert config.radio.tx_power_dbm == RadioConfig().tx_power_dbm


@pytest.mark.parametrize(
    "options, message",
    [
        ({"peb_treshold_m": 1.0}, "unknown key 'peb_treshold_m'; did you mean 'peb_threshold_m'"),
        ({"radio": {"noise_figure": 3}}, "unknown key 'radio.noise_figure'"),
        ({"radio": 3}, "'radio' must be a mapping"),
        ({"patch_size": 2.5}, "'patch_size' must be an integer"),
        ({"success_bonus": "ten"}, "'success_bonus' must be a number"),
        ({"success_bonus": float("nan")}, "NaN"),
    ],
)
def test_bad_options_name_the_key(options, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        build_dataclass(LocalizationConfig, options, where="test.yaml")


def test_invalid_values_are_rejected():
    with pytest.raises(ValueError, match="patch_size"):
        LocalizationConfig(patch_size=4)
    with pytest.raises(ValueError, match="peb_threshold_m"):
        LocalizationConfig(peb_threshold_m=0)


def test_every_shipped_config_loads():
    """Every training config and study file in configs/ and experiments/ (with the part files
    of experiments/*/parts/) is valid (study files resolve every run), and each recorded
    study writes beside its own file."""
    from pathlib import Path

    from pavrl.study.config import is_study_file, load_study
    from pavrl.training.config import load_config

    root = Path(__file__).resolve().parents[1]
    paths = sorted(root.glob("configs/**/*.yaml"))
    studies = sorted([*root.glob("experiments/*/*.yaml"), *root.glob("experiments/*/parts/*.yaml")])
    assert len(paths) >= 10 and len(studies) >= 10
    for path in paths:
        if is_study_file(path):
            assert load_study(path)[1], path
        else:
            load_config(path)
    for path in studies:
        settings, runs = load_study(path)
        assert runs, path
        assert Path(settings.out_dir) == path.relative_to(root).with_suffix(""), path


def test_configs_holds_only_the_curated_configs():
    """configs/ keeps at most 20 files at its top level; studies are records in experiments/."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "configs"
    files = [p for p in root.iterdir() if p.is_file()]
    assert len(files) <= 20, sorted(p.name for p in files)


def test_a_stored_auto_encoder_loads_as_the_convolutions_a_new_config_names_its_own():
    """Configs stored before agent.network.encoder had to be named said "auto", which trained
    the convolutions outside lockstep; a config a user writes must name "conv" or "mlp"."""
    from pavrl.training.config import ConfigError, load_config, stored_config, to_dict

    tree = to_dict(load_config())
    assert tree["agent"]["network"]["encoder"] == "mlp"
    tree["agent"]["network"]["encoder"] = "auto"
    assert stored_config(tree, "old checkpoint").agent.network.encoder == "conv"
    assert tree["agent"]["network"]["encoder"] == "auto"  # the caller's tree is left alone
    with pytest.raises(ConfigError, match="encoder"):
        load_config(None, ["agent.network.encoder=auto"])


def test_a_stored_config_of_fixed_cues_loads_as_the_innate_ones():
    """Configs stored before the innate cue values had their name said cues.mode "fixed" and
    cues.fixed_values: they load as "innate" and innate_values; a new config says "innate"."""
    from pavrl.training.config import ConfigError, load_config, stored_config, to_dict

    tree = to_dict(load_config())
    cues = tree["agent"]["pavlovian"]["cues"]
    cues["mode"] = "fixed"
    cues["fixed_values"] = cues.pop("innate_values")[::-1]
    loaded = stored_config(tree, "old checkpoint").agent.pavlovian.cues
    assert loaded.mode == "innate" and loaded.innate_values == (-2.0, -5.0, 5.0)
    assert cues["mode"] == "fixed"  # the caller's tree is left alone
    with pytest.raises(ConfigError, match="mode"):
        load_config(None, ["agent.pavlovian.cues.mode=fixed"])
