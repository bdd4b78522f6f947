"""Training on a distribution of maps, and evaluating on maps never seen."""

import json

import pytest

from pavrl.study.generalization import main as generalization_main
from pavrl.training.config import ConfigError, load_config
from pavrl.training.trainer import Trainer


def test_train_maps_are_refused_when_wrong(tmp_path):
    with pytest.raises(ConfigError, match="seed range 5-2 is empty"):
        load_config("configs/smoke.yaml", ['env.train_maps=["generated:20x16:5-2"]'])
    with pytest.raises(ConfigError, match="needs the deep agent"):
        load_config("configs/paper_tabular.yaml", ['env.train_maps=["generated:20x16:0-3"]'])


def test_an_agent_trained_on_many_maps_is_evaluated_on_unseen_ones(tmp_path, capsys):
    config = load_config(
        "configs/smoke.yaml",
        [
            'env.train_maps=["generated:20x16:0-7"]',
            "env.map=generated:20x16:99",
            f"train.runs_dir={tmp_path}",
            "train.name=many",
        ],
    )
    trainer = Trainer(config)
    assert len(trainer.engine.maps) == 8
    run = trainer.train()
    assert len(set(trainer.engine.env_map.tolist())) > 1  # the envs play different maps
    out = tmp_path / "report"
    code = generalization_main(
        [
            str(run),
            "--group",
            "held_out=generated:20x16:100-101",
            "--group",
            "paper=paper",
            "--episodes",
            "2",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    report = json.loads((out / "generalization.json").read_text())
    assert [r["map"] for r in report["rows"]] == ["generated:20x16:100", "generated:20x16:101", "paper"]
    assert report["rows"][2]["oracle_steps"] == 22  # the paper map's exact bound
    assert set(report["groups"]) == {"held_out", "paper"}
    assert "held_out (2)" in (out / "generalization.md").read_text()
    # Another policy on request: the target network's softmax, named in the report.
    softmax = tmp_path / "softmax"
    args = [str(run), "--group", "paper=paper", "--episodes", "2", "--out", str(softmax)]
    assert generalization_main([*args, "--network", "target", "--temperature", "100"]) == 0
    assert (
        json.loads((softmax / "generalization.json").read_text())["policy"]
        == "target network, softmax at 100"
    )
    assert "target network, softmax at 100" in (softmax / "generalization.md").read_text()
    assert generalization_main([*args, "--temperature", "-1"]) == 2
    # Bad input: a clear error, exit 2, before any evaluation.
    assert generalization_main([str(run), "--group", "x=nowhere_map", "--out", str(out)]) == 2
    assert "nowhere_map" in capsys.readouterr().err
