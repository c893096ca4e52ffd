"""``v2v train`` end to end on a small synthetic dataset: the model folder records the data
and split, reloads, and only the test split is left for evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from sim.cli import main

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from sim.dataset import write_dataset
    from sim.synthetic import default_config, generate_dataset

    folder = tmp_path_factory.mktemp("data") / "syn"
    write_dataset(generate_dataset(default_config(12), seed=5), folder)
    return folder


def test_train_writes_a_model_that_reloads(dataset, tmp_path, capsys):
    from predictor.persistence import load_model
    from sim.train import split_windows
    from sim.windows import dataset_id

    out = tmp_path / "model"
    code = main(["train", "--data", str(dataset), "--out", str(out), "--model", "gru",
                 "--seed", "2", "--split-seed", "1", "--stride", "5"])
    lines = capsys.readouterr().out.splitlines()
    assert code == 0, lines
    assert lines[0].startswith("trained gru on ") and lines[-1] == f"wrote {out}"
    meta = json.loads((out / "model.json").read_text())
    assert meta["data_id"] == dataset_id(dataset) and meta["split_seed"] == 1
    assert meta["model"] == "gru" and meta["config"]["seed"] == 2
    model = load_model(out)
    windows, masks = split_windows(dataset, 1)
    assert masks["train"].any() and masks["test"].any()
    test = windows.subset(masks["test"])
    pred = model.predict(test)
    assert pred.shape == (len(test), 10, 2) and np.isfinite(pred).all()
    assert not set(test.scenario_id) & set(windows.scenario_id[masks["train"]])


def test_train_errors_are_one_line(dataset, tmp_path, capsys):
    code = main(["train", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and len(err.splitlines()) == 1
    with pytest.raises(SystemExit):
        main(["train", "--data", str(dataset), "--out", str(tmp_path / "m"), "--model", "x"])


def test_evaluate_scores_only_the_test_split_of_the_training_data(dataset, tmp_path):
    from sim.evaluate import evaluate
    from sim.train import train

    train(dataset, tmp_path / "m", model="paper", split_seed=2, stride_steps=5)
    info = evaluate(dataset, tmp_path / "eval", model=tmp_path / "m", n_boot=0)
    assert info["split"] == "test" and "paper" in info["models"]
    assert info["model"]["split_seed"] == 2
