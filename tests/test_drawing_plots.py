"""The figures of avos.drawing: what each draws from the numbers it is given, and the contact sheet's grid."""

import numpy as np
from avos.drawing.plots import (
    plot_approaching,
    plot_exploration,
    plot_learning_curve,
    plot_validation_curves,
    pyplot,
)
from avos.drawing.sheets import TILE_WIDTH, contact_sheet

PNG = b"\x89PNG\r\n\x1a\n"


def test_pyplot_draws_off_screen():
    assert pyplot().get_backend().lower() == "agg"


def test_exploration_has_a_panel_per_difficulty_and_the_given_legend(tmp_path, legends):
    results = {
        "a": {"all": {"curve": [0.1, 0.5]}, "simple": {"curve": [0.2, 0.6]}, "hard": {"curve": [0.0, 0.4]}},
        "b": {"all": {"curve": [0.3, 0.3]}, "simple": {"curve": [0.3, 0.3]}},
    }
    plot_exploration(results, tmp_path / "fig4.png", {"a": "Method A", "b": "Method B"})
    assert (tmp_path / "fig4.png").read_bytes()[:8] == PNG
    assert legends["fig4.png"] == ["Method A"]  # the legend sits in the last panel (hard), where only A ran
    assert not pyplot().get_fignums()  # the figure is closed once written


def test_approaching_splits_only_the_methods_apart_and_skips_empty_parts(tmp_path, legends):
    curve = {"mean_confidence": [0.2, 0.4, 0.6]}
    results = {
        "agent": {"all": curve, "successful": curve, "unsuccessful": {"mean_confidence": None}},
        "other": {"all": curve, "successful": curve, "unsuccessful": curve},
    }
    plot_approaching(results, tmp_path / "fig5.png", {"agent": "Ours", "other": "AIC"}, apart=["agent"])
    assert legends["fig5.png"] == ["Ours (successful)", "AIC"]


def test_learning_curves(tmp_path, legends):
    rows = [
        {"steps": "100", "validation_success": "0.2", "train_success": "0.1", "minutes": "1.0", "note": ""},
        {"steps": "200", "validation_success": "0.5", "train_success": "0.3", "minutes": "", "note": ""},
    ]
    plot_learning_curve(rows, tmp_path / "curve.png")
    assert legends["curve.png"] == ["validation (greedy)", "training episodes (ε-greedy)"]
    runs = [("pqn", {"seed 0": rows, "seed 1": rows}), ("drqn", {"seed 0": rows})]
    plot_validation_curves(runs, tmp_path / "all.png", x="minutes")  # an empty minute is a gap, not an error
    assert legends["all.png"] == ["pqn seed 0", "pqn seed 1", "drqn seed 0"]


def test_contact_sheet_is_a_grid_padded_to_full_rows():
    rgb = np.full((54, 96, 3), 100, np.uint8)
    boxes = np.array([[10, 10, 40, 30, 1]])
    views = [(f"scan {k}", rgb, boxes if k % 2 else boxes[:0]) for k in range(5)]
    sheet = contact_sheet(iter(views), names=["thing"], columns=4)
    tile_height = int(54 * TILE_WIDTH / 96)
    assert sheet.shape == (2 * tile_height, 4 * TILE_WIDTH, 3)
    assert not sheet[tile_height:, TILE_WIDTH:].any()  # the second row's three missing tiles are black
    assert sheet[tile_height:, :TILE_WIDTH].any()
