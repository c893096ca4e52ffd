"""predictor.persistence: model folders reload to identical predictions; anything tampered
or mismatched is refused with ModelFolderError, and nothing in a folder is executed."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from predictor import ModelFolderError, TrainConfig
from predictor.paper import PaperPredictor, PaperResidualPredictor
from predictor.persistence import load_model, read_model_info, save_model
from predictor.sequence import GRUPredictor
from tests.nets_data import lane_change_windows

torch.set_num_threads(1)

FAST = TrainConfig(max_epochs=3, patience=2)


@pytest.fixture(scope="module")
def data():
    return lane_change_windows(10, seed=21), lane_change_windows(4, seed=22), \
        lane_change_windows(4, seed=23)


@pytest.fixture(scope="module")
def saved(data, tmp_path_factory):
    train, val, _ = data
    model = PaperPredictor(train=FAST, seed=2).fit(train, val)
    folder = save_model(model, tmp_path_factory.mktemp("m") / "paper", data_id="abc",
                        split_seed=7)
    return model, folder


@pytest.mark.parametrize("cls", [PaperPredictor, PaperResidualPredictor, GRUPredictor])
def test_saved_model_reloads_to_identical_predictions(cls, data, tmp_path):
    train, val, test = data
    model = cls(train=FAST, seed=1).fit(train, val)
    save_model(model, tmp_path / "m", data_id="d1", split_seed=3)
    back = load_model(tmp_path / "m")
    assert type(back) is cls and back.name == model.name
    np.testing.assert_array_equal(back.predict(test), model.predict(test))
    info = read_model_info(tmp_path / "m")
    assert info["data_id"] == "d1" and info["split_seed"] == 3 and info["model"] == cls.name
    assert info["config"]["seed"] == 1


def test_a_paper_model_keeps_its_rnn_inputs(data, tmp_path):
    train, val, test = data
    inputs = ("yaw_rate_dps", "lateral_residual_m")
    model = PaperPredictor(train=FAST, rnn_inputs=inputs).fit(train, val)
    back = load_model(save_model(model, tmp_path / "m", data_id="d", split_seed=0))
    assert back.rnn_inputs == inputs
    np.testing.assert_array_equal(back.predict(test), model.predict(test))


def _edit(folder, tmp_path, change):
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    meta = json.loads((copy / "model.json").read_text())
    change(meta, copy)
    (copy / "model.json").write_text(json.dumps(meta))
    return copy


@pytest.mark.parametrize("change, match", [
    (lambda m, f: m.update(version=99), "'version' is 99"),
    (lambda m, f: m.update(format="pickle"), "'format' must be"),
    (lambda m, f: m.update(model="evil"), "'model' must be one of"),
    (lambda m, f: m.pop("stats"), "missing \\['stats'\\]"),
    (lambda m, f: m.update(extra=1), "unexpected \\['extra'\\]"),
    (lambda m, f: m.update(weights_file="../x.pt"), "'weights_file'"),
    (lambda m, f: m.update(split_seed="7"), "'split_seed'"),
    (lambda m, f: m["config"].update(hidden=21), "does not fit"),
    (lambda m, f: m["config"].pop("seed"), "does not fit"),
    (lambda m, f: m["config"].update(rnn_inputs=["heading_deg", "lateral_residual_m"]),
     "does not fit"),
    (lambda m, f: m["config"].update(rnn_inputs=["__import__"]), "does not fit"),
    (lambda m, f: m["stats"]["normalizer"].update(low=[0.0]), "does not fit"),
    (lambda m, f: m["config"]["preprocessing"].update(difference="yes"), "does not fit"),
    (lambda m, f: (f / "weights.pt").write_bytes((f / "weights.pt").read_bytes() + b"x"),
     "SHA-256 does not match"),
    (lambda m, f: (f / "weights.pt").unlink(), "weights.pt: missing"),
])
def test_tampered_or_mismatched_folder_is_refused(saved, tmp_path, change, match):
    copy = _edit(saved[1], tmp_path, change)
    with pytest.raises(ModelFolderError, match=match):
        load_model(copy)


def test_not_a_folder_and_bad_json(tmp_path):
    with pytest.raises(ModelFolderError, match="no such directory"):
        load_model(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ModelFolderError, match="model.json: missing"):
        load_model(tmp_path / "empty")
    (tmp_path / "empty" / "model.json").write_text("{not json")
    with pytest.raises(ModelFolderError, match="not valid JSON"):
        load_model(tmp_path / "empty")


class _Boom:
    def __reduce__(self):
        return (print, ("executed!",))


def test_weights_that_would_run_code_are_refused_even_with_a_matching_hash(saved, tmp_path,
                                                                           capsys):
    import hashlib

    def plant(meta, folder):
        payload = pickle.dumps({"x": _Boom()})
        (folder / "weights.pt").write_bytes(payload)
        meta["weights_sha256"] = hashlib.sha256(payload).hexdigest()
    copy = _edit(saved[1], tmp_path, plant)
    with pytest.raises(ModelFolderError, match="not a plain tensor file"):
        load_model(copy)
    assert "executed!" not in capsys.readouterr().out


def test_wrong_tensor_shapes_are_refused(saved, tmp_path):
    import hashlib

    def swap(meta, folder):
        tensors = torch.load(folder / "weights.pt", weights_only=True)
        key = next(iter(tensors))
        tensors[key] = torch.zeros(3, 3)
        torch.save(tensors, folder / "weights.pt")
        meta["weights_sha256"] = hashlib.sha256((folder / "weights.pt").read_bytes()).hexdigest()
    copy = _edit(saved[1], tmp_path, swap)
    with pytest.raises(ModelFolderError, match="has shape"):
        load_model(copy)


def test_save_rejects_unfitted_or_foreign_models(tmp_path):
    from predictor import ConfigError, PredictorError
    with pytest.raises(ConfigError, match="not fitted"):
        save_model(PaperPredictor(), tmp_path / "m", data_id="x", split_seed=0)
    with pytest.raises(PredictorError, match="must be one of"):
        save_model(object(), tmp_path / "m", data_id="x", split_seed=0)
