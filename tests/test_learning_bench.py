"""`avos bench learn`'s measurement (with its profile and the reference learner) and PQN's train.device."""

import pytest
import torch
from avos import AvosError
from avos.env.synthetic import write_synthetic_store
from avos.training_bench import learning_flops, learning_speed
from sb3_drqn.profiling import flop_counter, matmul_peak

torch.set_num_threads(1)
PQN_TINY = ["train.n_envs=8", "pqn.n_steps=8", "pqn.n_minibatches=2", "env.budget=20"]
SECTIONS = {"acting forward", "env step", "truncation values", "rollout copies", "Q(λ) returns", "minibatch copies",
            "BPTT forward", "backward", "optimiser"}  # fmt: skip


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    return write_synthetic_store(root / "store", {"train": ["Home_001_1", "Home_002_1"]})


@pytest.mark.parametrize("reference", [False, True], ids=["pqn", "reference"])
def test_the_profile_names_every_section_and_fits_in_the_timed_stretch(store, reference):
    speed = learning_speed("configs/pqn.yaml", store, 1.0, PQN_TINY, profile=True, reference=reference)
    assert speed.algorithm == ("pqn (reference)" if reference else "pqn")
    assert speed.updates > 0 and speed.env_steps > 0 and speed.cpu_seconds > 0
    assert set(speed.sections.wall) == SECTIONS
    assert 0 < sum(speed.sections.wall.values()) <= speed.seconds
    assert learning_speed("configs/pqn.yaml", store, 0.2, PQN_TINY).sections is None


def test_the_flop_counter_counts_the_cpu_lstm_by_hand():
    lstm, x = torch.nn.LSTM(8, 16, num_layers=2), torch.randn(5, 3, 8)  # 5 steps of 3 sequences
    forward = 2 * 5 * 3 * ((64 * 8 + 64 * 16) + (64 * 16 + 64 * 16))  # per layer: input and recurrent products
    with flop_counter() as counted:
        with torch.no_grad():
            lstm(x)
    assert counted.get_total_flops() == forward
    with flop_counter() as counted:
        lstm(x)[0].sum().backward()
    assert counted.get_total_flops() == 3 * forward  # the backward pass twice the forward's products


def test_flops_per_env_step_grow_by_one_update_per_epoch(store):
    per_step = [learning_flops("configs/pqn.yaml", store, 256, [*PQN_TINY, f"pqn.n_epochs={k}"]) for k in (1, 2, 3)]
    acting = per_step[0] - (per_step[1] - per_step[0])
    assert acting > 0 and per_step[2] - per_step[1] == pytest.approx(per_step[1] - per_step[0], rel=0.05)
    # the reference learner runs the lookup keys' first layer on every gathered row, not on the distinct ones
    assert learning_flops("configs/pqn.yaml", store, 256, PQN_TINY, reference=True) > per_step[1]
    assert matmul_peak((64,), 0.05) > 0


def test_cuda_is_refused_in_one_line_where_torch_finds_none(store, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(
        AvosError, match=r"^train.device: cuda, but torch finds no CUDA GPU here; set train.device: cpu.$"
    ):
        learning_speed("configs/pqn.yaml", store, 0.2, [*PQN_TINY, "train.device=cuda"])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_pqn_rolls_out_and_updates_on_the_gpu(store, tmp_path):
    from pathlib import Path

    from avos.config import load_config
    from avos.training import TrainConfig, agent_view, input_keys, make_model, training_env

    cfg = load_config(TrainConfig, "configs/pqn.yaml", [*PQN_TINY, "train.device=cuda"])
    env, lookup = training_env(cfg, store, 0)
    model = make_model(cfg, agent_view(env, input_keys(cfg.net)), lookup, Path(tmp_path), 0)
    before = [p.detach().clone() for p in model.policy.q_net.parameters()]
    model.learn(8 * 8 * 3)
    assert model._n_updates > 0
    assert all(t.is_cuda for t in model.rollout.observations.values()) and model.rollout.values.is_cuda
    assert model.policy.q_net.lookup.table("view").is_cuda
    after = list(model.policy.q_net.parameters())
    assert all(p.is_cuda for p in after) and any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))
    assert torch.isfinite(model.rollout.values).all()


def test_cli_bench_learn_shows_both_learners_and_their_profiles(store):
    from typer.testing import CliRunner

    from avos_cli.main import app

    args = ["bench", "learn", "--store", str(store), "--config", "configs/pqn.yaml", "--seconds", "0.5",
            "--repeats", "1", "--reference", "--profile", "--flops", "--flops-steps", "64",
            *(a for s in PQN_TINY for a in ("--set", s))]  # fmt: skip
    result = CliRunner().invoke(app, args, env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "pqn (reference)" in result.output and "CPU s per 1M steps" in result.output
    assert "Where pqn's time goes" in result.output and "Where pqn (reference)'s time goes" in result.output
    assert "BPTT forward" in result.output and "rest (callbacks, logging)" in result.output
    assert "Arithmetic bound" in result.output and "MFLOP per env step" in result.output
