"""Method ids parse once into a typed spec; the registry builds every method; one summary schema."""

import json

import pytest
from avos import AvosError
from avos.evaluation.methods import make_method
from avos.evaluation.metrics import Rate
from avos.evaluation.summary import EvaluationSummary
from avos.policy import MethodSpec, UnknownMethodError, agent_id, expand_seeds, parse_method


def test_method_ids_parse_into_specs(tmp_path):
    assert parse_method("bayesian") == MethodSpec("bayesian", "bayesian")
    run = parse_method("ours:runs/x")
    assert run.is_agent and run.run.as_posix() == "runs/x" and run.seed is None and run.folder == run.run
    seed = parse_method("ours:./runs/x/seed_3")
    assert seed.seed == 3 and seed.folder.as_posix() == "runs/x/seed_3" and seed.same_run(run)
    assert parse_method("ours:runs/x/seed_*").every_seed
    assert not parse_method("ours:runs/y").same_run(run) and not parse_method("random").is_agent
    with pytest.raises(UnknownMethodError, match="give the run folder"):
        parse_method("ours:")
    with pytest.raises(ValueError, match="not the trained agent"):
        _ = parse_method("random").folder


def test_every_seed_expands_to_the_seed_folders_in_order(tmp_path):
    for k in (10, 2, 0):
        (tmp_path / f"seed_{k}").mkdir()
    (tmp_path / "seed_notes").mkdir()  # not a seed folder
    assert expand_seeds(["random", f"ours:{tmp_path}/seed_*"]) == ["random"] + [
        agent_id(tmp_path, k) for k in (0, 2, 10)
    ]
    with pytest.raises(AvosError, match="no seed_K folders"):
        expand_seeds([f"ours:{tmp_path / 'empty'}/seed_*"])


def test_the_registry_builds_the_agent_and_refuses_unknown_ids_by_type(tmp_path):
    with pytest.raises(UnknownMethodError, match="unknown method 'nope'; use one of random, .*or ours:RUN"):
        make_method("nope", None)
    with pytest.raises(UnknownMethodError, match="expand it to its seeds"):
        make_method(f"ours:{tmp_path}/seed_*", None)
    with pytest.raises(AvosError, match="no trained model"):  # the agent's builder ran: it looked for the model
        make_method(f"ours:{tmp_path}", None)


def test_summaries_round_trip_and_bad_ones_name_the_key(tmp_path):
    summary = EvaluationSummary(
        "termination", "s", "gt", 1, 125, 10, 4, methods={"random": {"all": Rate.of(1, 4).to_json()}}
    )
    summary.write(tmp_path / "summary.json")
    back = EvaluationSummary.read(tmp_path / "summary.json")
    assert back == summary and Rate.from_json(back.methods["random"]["all"]) == Rate(
        4, 0.25, Rate.of(1, 4).success_rate_ci
    )
    assert Rate.of(0, 0) == Rate(0, None, (None, None))
    data = json.loads((tmp_path / "summary.json").read_text())
    del data["budget"]
    (tmp_path / "summary.json").write_text(json.dumps(data))
    with pytest.raises(AvosError, match="key 'budget' is missing"):
        EvaluationSummary.read(tmp_path / "summary.json")
    (tmp_path / "summary.json").write_text(json.dumps({"seeds": []}))
    with pytest.raises(AvosError, match="key 'protocol' is None"):
        EvaluationSummary.read(tmp_path / "summary.json")
