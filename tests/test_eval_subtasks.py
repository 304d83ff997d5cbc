"""The subtask protocols on a hand-built store: exploration curves, approaching curves, termination oracle."""

import numpy as np
import pytest
from avos.dataset.instances import INSTANCE_IDS, NUM_INSTANCES
from avos.env import Task, load_tables
from avos.evaluation.subtasks import (
    evaluate_subtask,
    exploration_curve,
    oracle_moves,
    summarize_approaching,
    swap_targets,
)
from avos.store import write_scan_features, write_store_info

SCAN = "Home_005_2"
TARGET = "mahatma_rice"  # a test object
ROW = INSTANCE_IDS[TARGET] - 1
DIM = 4
# Five positions in a row; image 2p + h is position p facing +x (h = 0) or -x (h = 1).
NAMES = [f"00052000{i + 1:03d}0101.jpg" for i in range(10)]
CONFIDENCE = [0.1, 0.2, 0.4, 0.7, 0.6]  # the rice's top box facing +x from each position
DECLARABLE = (6,)  # P3 facing +x


def line_moves(n_pos: int) -> np.ndarray:
    moves = np.full((2 * n_pos, 6), -1, dtype=np.int32)
    for p in range(n_pos):
        for h in range(2):
            ahead, behind = (p + 1, p - 1) if h == 0 else (p - 1, p + 1)
            moves[2 * p + h, 0] = 2 * ahead + h if 0 <= ahead < n_pos else -1
            moves[2 * p + h, 1] = 2 * behind + h if 0 <= behind < n_pos else -1
            moves[2 * p + h, 4] = moves[2 * p + h, 5] = 2 * p + (1 - h)
    return moves


def make_store(root):
    n = len(NAMES)
    objects = np.tile(np.array([-1, -1, -1, 0], np.float32), (n, NUM_INSTANCES, 1))
    top_boxes = np.full((n, NUM_INSTANCES, 4), -1, np.float32)
    in_view = np.zeros((n, NUM_INSTANCES), bool)
    declarable = np.zeros((n, NUM_INSTANCES), bool)
    for p, c in enumerate(CONFIDENCE):
        objects[2 * p, ROW] = [0.5, 0.5, 0.05 * (p + 1), c]
        top_boxes[2 * p, ROW] = [10, 10, 20 + 10 * p, 30]
        in_view[2 * p, ROW] = True
    declarable[list(DECLARABLE), ROW] = True
    arrays = {
        "objects": objects,
        "top_boxes": top_boxes,
        "view": np.zeros((n, DIM), np.float32),
        "crop_index": np.full((n, NUM_INSTANCES), -1, np.int32),
        "crops": np.zeros((0, DIM), np.float32),
        "declarable": declarable,
        "in_view": in_view,
        "moves": line_moves(5),
        "positions": np.repeat(np.arange(5, dtype=np.float32)[:, None] * [0.5, 0], 2, axis=0).astype(np.float32),
        "headings": np.tile(np.array([0, np.pi], np.float32), 5),
    }
    settings = {"proposals": "gt", "embedding_model": "test"}
    write_scan_features(root / SCAN, SCAN, NAMES, arrays, settings)
    splits = {"train": {}, "test_arrangement": {SCAN: "simple"}, "test_apartment": {}}
    write_store_info(root, {**settings, "splits": splits})
    return root


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return make_store(tmp_path_factory.mktemp("subtasks") / "store")


class Scripted:
    """Moves by a fixed list of actions (then forward); declares when the target's confidence > 0.3."""

    name = "scripted"

    def __init__(self, actions=(), threshold=0.3):
        self.actions, self.threshold = list(actions), threshold

    def reset(self, info, rng):
        self.t = 0

    def act(self, obs, info):
        self.t += 1
        return self.actions[self.t - 1] if self.t <= len(self.actions) else 1

    def wants_to_declare(self, obs, info):
        return bool(obs["objects"][INSTANCE_IDS[info["target"]] - 1, 4] > self.threshold)


def scripted_factory(name, tables):
    return {
        "forward": Scripted(),
        "turn-away": Scripted([5, 1, 1, 1]),
        "never": Scripted(threshold=2.0),
        "always": Scripted(threshold=-1.0),
        "threshold": Scripted(),
    }[name]


def tasks(starts, target=TARGET):
    return [Task(SCAN, target, NAMES[i]) for i in starts]


def test_exploration_curve_is_monotone_and_counts_the_first_view():
    rows = [{"first_in_view": f} for f in (0, 3, 3, 10, -1)]
    curve = exploration_curve(rows, 12)
    assert np.all(np.diff(curve) >= 0)
    assert curve[0] == 0.2 and curve[2] == 0.6 and curve[9] == 0.8 and curve[-1] == 0.8


def test_exploration_protocol(store, tmp_path):
    # from P0 facing -x (rice not in view): forward is blocked, so "forward" never sees it; turn-away turns
    # round at once (step 1 shows the rice) and then walks on
    summary = evaluate_subtask("exploration", store, tasks([1, 0]), ["forward", "turn-away"], tmp_path, budget=8,
                               factory=scripted_factory)  # fmt: skip
    turn = summary.methods["turn-away"]["all"]
    assert turn["curve"] == [1.0] * 8  # start 1 in view after its first action; start 0 in view from the outset
    forward = summary.methods["forward"]["simple"]
    assert forward["curve"][0] == 0.5 and forward["success_rate"] == 0.5 and np.all(np.diff(forward["curve"]) >= 0)
    assert (tmp_path / "fig4_exploration.png").stat().st_size > 1000


def test_approaching_protocol_splits_successes(store, tmp_path):
    summary = evaluate_subtask("approaching", store, tasks([0, 2, 4]), ["forward"], tmp_path,
                               factory=scripted_factory)  # fmt: skip
    rows = (tmp_path / "episodes.csv").read_text().splitlines()
    assert len(rows) == 4
    forward = summary.methods["forward"]
    # forward from P0/P1/P2 facing +x: confidences rise along the row and stay at P4 (0.6); no declaration
    assert forward["all"]["episodes"] == 3 and forward["successful"]["episodes"] == 0
    assert forward["all"]["mean_confidence"][0] == pytest.approx(np.mean([0.1, 0.2, 0.4]), abs=1e-6)
    assert forward["all"]["mean_confidence"][-1] == pytest.approx(0.6)
    assert (tmp_path / "fig5_approaching.png").stat().st_size > 1000
    hand = [
        {"method": "ours:r", "conf_0": 0.2, "success": True, **{f"conf_{t}": 0.2 + 0.05 * t for t in range(1, 11)}},
        {"method": "ours:r", "conf_0": 0.3, "success": False, **{f"conf_{t}": 0.3 - 0.02 * t for t in range(1, 11)}},
        {"method": "ours:r", "conf_0": 0.9, "success": True, **{f"conf_{t}": 0.9 for t in range(1, 11)}},
    ]
    split = summarize_approaching(hand, ["ours:r"])["ours:r"]
    assert split["all"]["episodes"] == 2 and split["share_successful"] == 0.5  # the 0.9 start is left out
    assert split["successful"]["mean_confidence"][-1] == pytest.approx(0.7)
    assert split["unsuccessful"]["mean_confidence"][-1] == pytest.approx(0.1)


def test_termination_oracle_climbs_and_stops_when_no_neighbour_rises(store):
    tables = load_tables(store)
    path, taken, image = [], [], 0
    while (move := int(oracle_moves(tables, np.array([image]), np.array([ROW]))[0])) >= 0:
        image = int(tables.next_pose[image * 7 + move])
        path.append(image)
        taken.append(move)
    assert path == [2, 4, 6]  # P1, P2, P3 facing +x; P4 (0.6) and turning (0) are lower than P3's 0.7
    # from P4 (0.6) backward to P3 (0.7); many poses at once, each on its own
    assert oracle_moves(tables, np.array([8, 0, 6]), np.full(3, ROW)).tolist() == [2, taken[0], -1]


def test_swapped_rows_alternate(store):
    tables = load_tables(store)
    swapped, visible = swap_targets(tables, tasks([0, 2, 4, 0, 2]), seed=0)
    assert visible == [TARGET] * 5
    assert [t.target == TARGET for t in swapped] == [True, False, True, False, True]
    assert all(t.target != TARGET and t.start == NAMES[s] for t, s in zip(swapped[1::2], (2, 0), strict=True))
    again, _ = swap_targets(tables, tasks([0, 2, 4, 0, 2]), seed=0)
    assert again == swapped


def test_termination_protocol_scores_only_the_declaration(store, tmp_path):
    summary = evaluate_subtask("termination", store, tasks([0, 2, 4, 0, 2, 4]), ["threshold", "never", "always"],
                               tmp_path, factory=scripted_factory)  # fmt: skip
    methods = summary.methods
    assert methods["threshold"]["all"]["success_rate"] == 1.0  # the swapped target has no box: never declared
    assert methods["never"]["all"]["success_rate"] == 0.5
    assert methods["never"]["swapped_rows"]["success_rate"] == 1.0
    assert methods["always"]["target_rows"]["success_rate"] == 1.0
    header, *rows = (tmp_path / "episodes.csv").read_text().splitlines()
    cols = header.split(",")
    never = [dict(zip(cols, r.split(","), strict=True)) for r in rows if ",never," in r]
    assert [int(r["oracle_steps"]) for r in never] == [3, 2, 1, 3, 2, 1]  # the oracle always ends at P3
    assert {float(r["confidence_end"]) for r in never} == {0.7}
