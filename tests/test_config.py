"""Typed configs: YAML and ``--set`` overrides, and errors that say where the bad key came from."""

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


def test_extends_errors_name_the_file(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("extends: missing.yaml\n")
    with pytest.raises(AvosError, match=f"^{tmp_path / 'missing.yaml'}: config file not found"):
        load_config(TrainConfig, a)
    a.write_text("extends: b.yaml\n")
    b.write_text("extends: a.yaml\n")
    with pytest.raises(AvosError, match=f"^{a}: 'extends' leads back to this file"):
        load_config(TrainConfig, a)
    a.write_text("extends: [b.yaml]\n")
    with pytest.raises(AvosError, match=f"^{a}: 'extends' must be the path of another config file"):
        load_config(TrainConfig, a)


def test_a_bad_key_is_reported_in_the_file_that_sets_it(tmp_path):
    base, variant = tmp_path / "base.yaml", tmp_path / "variant.yaml"
    base.write_text("pqn: {n_epoch: 2}\n")
    variant.write_text("extends: base.yaml\npqn: {n_steps: 16}\n")
    with pytest.raises(AvosError, match=f"^{base}: unknown config key 'pqn.n_epoch'; did you mean 'pqn.n_epochs'"):
        load_config(TrainConfig, variant)
    variant.write_text("extends: base.yaml\npqn: {n_steps: -1}\n")
    base.write_text("pqn: {n_epochs: 2}\n")
    with pytest.raises(AvosError, match=f"^{variant}: bad value for 'pqn.n_steps'"):
        load_config(TrainConfig, variant)
    with pytest.raises(AvosError, match="^--set: bad value for 'pqn.n_steps'"):  # the override sets it last
        load_config(TrainConfig, variant, ["pqn.n_steps=-2"])
