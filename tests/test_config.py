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
