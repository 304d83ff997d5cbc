"""Typed configs: YAML and ``--set`` overrides, and errors that say where the bad key came from."""

import re

import pytest
from avos import AvosError
from avos.baselines.base import BaselinesConfig
from avos.config import load_config, nearest_key
from avos.training import TrainConfig


def test_set_overrides_the_file(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text("threshold: 0.2\n")
    config = load_config(BaselinesConfig, path, ["threshold=0.6", "bayesian.voxel_size=0.25"])
    assert config.threshold == 0.6 and config.bayesian.voxel_size == 0.25


@pytest.mark.parametrize("path", [None, "configs/quick.yaml"])
def test_an_unknown_set_key_names_set_and_the_nearest_key(path):
    with pytest.raises(AvosError) as error:
        load_config(TrainConfig, path, ["drqn.learning_rat=1"])
    assert str(error.value) == "--set: unknown config key 'drqn.learning_rat'; did you mean 'drqn.learning_rate'?"
    with pytest.raises(AvosError, match="^--set: unknown config key 'thresold'; did you mean 'threshold'\\?$"):
        load_config(BaselinesConfig, None, ["thresold=0.5"])


def test_a_bad_set_value_names_set(tmp_path):
    with pytest.raises(AvosError, match="^--set: bad value for 'threshold': "):
        load_config(BaselinesConfig, None, ["threshold=2"])


def test_errors_in_the_file_name_the_file(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text("threshold: 2\n")
    with pytest.raises(AvosError, match=f"^{path}: bad value for 'threshold'"):
        load_config(BaselinesConfig, path, ["rotating_turns=3"])
    path.write_text("bayesian:\n  voxel_sise: 0.2\n")
    with pytest.raises(AvosError, match="unknown config key 'bayesian.voxel_sise'; did you mean 'bayesian.voxel_size'"):
        load_config(BaselinesConfig, path)
    path.write_text("threshold: 2\n")
    assert load_config(BaselinesConfig, path, ["threshold=0.5"]).threshold == 0.5  # --set replaces the bad value
    with pytest.raises(AvosError, match="^--set: bad value for 'threshold'"):
        load_config(BaselinesConfig, path, ["threshold=-1"])


def test_no_suggestion_when_nothing_is_close():
    assert nearest_key(BaselinesConfig, ("zzzz",)) is None
    with pytest.raises(AvosError, match="unknown config key 'zzzz'; remove it or check its spelling"):
        load_config(BaselinesConfig, None, ["zzzz=1"])


def test_a_file_extends_another_and_changes_only_what_it_names():
    tuned = load_config(TrainConfig, "configs/pqn-tuned.yaml")
    base = load_config(TrainConfig, "configs/pqn.yaml")
    changed = {k for k, v in tuned.net.model_dump().items() if base.net.model_dump()[k] != v}
    assert changed == {"lstm_hidden", "input_dropout"}
    assert tuned.net.input_dropout == {**base.net.input_dropout, "crop": 0.4}  # merged key by key
    assert (tuned.pqn.n_epochs, tuned.pqn.reward_scale, tuned.train) == (3, base.pqn.reward_scale, base.train)
    assert load_config(TrainConfig, "configs/pqn-tuned.yaml", ["pqn.n_epochs=5"]).pqn.n_epochs == 5


VARIANT = "extends: b.yaml\npqn: {n_steps: -1}\n"  # a.yaml: a bad value of its own over a good base b.yaml


@pytest.mark.parametrize(
    "files, overrides, where, message",
    [
        ({"a": "extends: missing.yaml\n"}, [], "missing", "config file not found"),
        ({"a": "extends: b.yaml\n", "b": "extends: a.yaml\n"}, [], "a", "'extends' leads back to this file"),
        ({"a": "extends: [b.yaml]\n"}, [], "a", "'extends' must be the path of another config file"),
        # a bad key is reported in the file that sets it: the base, the file given, or --set (which comes last)
        ({"a": "extends: b.yaml\n", "b": "pqn: {n_epoch: 2}\n"}, [], "b",
         "unknown config key 'pqn.n_epoch'; did you mean 'pqn.n_epochs'"),
        ({"a": VARIANT, "b": "pqn: {n_epochs: 2}\n"}, [], "a", "bad value for 'pqn.n_steps'"),
        ({"a": VARIANT, "b": "pqn: {n_epochs: 2}\n"}, ["pqn.n_steps=-2"], "--set", "bad value for 'pqn.n_steps'"),
    ],
)  # fmt: skip
def test_config_errors_name_the_file_to_mend(tmp_path, files, overrides, where, message):
    for name, text in files.items():
        (tmp_path / f"{name}.yaml").write_text(text)
    source = where if where == "--set" else str(tmp_path / f"{where}.yaml")
    with pytest.raises(AvosError, match=f"^{re.escape(source)}: {re.escape(message)}"):
        load_config(TrainConfig, tmp_path / "a.yaml", overrides)
