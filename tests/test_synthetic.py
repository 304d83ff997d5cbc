"""The synthetic world: determinism, atomic scans, AVD structure, the CLI."""

import hashlib
import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from avos import AvosError
from avos.dataset import load_scan, open_world
from avos.dataset.instances import TEST_OBJECTS, group_of, scan_name_of_image
from avos.perception.cache import _scans_to_build
from avos.synthetic import appearance
from avos.synthetic.scan import ScanSpec, generate_scan
from avos.synthetic.world import PRESETS, resolve_preset, world_specs
from typer.testing import CliRunner

from avos_cli.main import app

MINI = ScanSpec(home=101, arrangement=1, difficulty="simple", seed=3, width=64, height=36, scale=0.6, spacing=0.6)


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_same_seed_gives_byte_identical_scans(tmp_path):
    generate_scan(MINI, tmp_path / "a")
    generate_scan(MINI, tmp_path / "b")
    a, b = _digest(tmp_path / "a"), _digest(tmp_path / "b")
    assert a == b
    assert any(k.endswith("image_structs.mat") for k in a) and any(k.endswith(".jpg") for k in a)
    other = ScanSpec(**{**MINI.__dict__, "seed": 4})
    generate_scan(other, tmp_path / "c")
    assert _digest(tmp_path / "c") != a


def test_interrupted_scan_leaves_nothing_that_looks_complete(tmp_path, monkeypatch):
    import avos.synthetic.scan as scan_module

    calls = {"n": 0}
    real = scan_module.cv2.imwrite

    def failing_imwrite(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 20:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(scan_module.cv2, "imwrite", failing_imwrite)
    with pytest.raises(KeyboardInterrupt):
        generate_scan(MINI, tmp_path)
    assert not (tmp_path / MINI.name).exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no temporary folder left either


def test_generated_scan_has_avd_structure(tmp_path):
    summary = generate_scan(MINI, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scan = load_scan(tmp_path / MINI.name)
    assert len(scan) == summary["images"] == summary["positions"] * 12
    assert all(scan_name_of_image(n) == MINI.name for n in scan.image_names)
    moves = scan.moves
    for start in range(len(scan)):  # twelve rotate_cw return to the start, and never earlier
        i = start
        for step in range(12):
            i = moves[i, 5]
            assert (i == start) == (step == 11)
        assert moves[moves[start, 5], 4] == start  # ccw undoes cw
    # left and right are sideways: perpendicular to the heading, same heading after the move
    for col, sign in ((2, -1), (3, 1)):
        for i in np.flatnonzero(moves[:, col] >= 0):
            j = moves[i, col]
            d = (scan.positions[j] - scan.positions[i])[[0, 2]]
            h = scan.headings[i]
            right = np.array([-np.sin(h), np.cos(h)])
            assert sign * d @ right > 0.8 * np.linalg.norm(d)
            assert np.isclose(scan.headings[j], h)
    # every test object is placed, and boxes lie inside the image
    layout = json.loads((tmp_path / MINI.name / "synthetic_layout.json").read_text())
    placed = {o["instance"] for o in layout["arrangement"]["objects"]}
    assert {appearance.INSTANCE_NAMES.index(n) + 1 for n in TEST_OBJECTS} <= placed
    assert 10 <= len(placed) <= 18
    for b in scan.boxes:
        assert ((b[:, 0] >= 0) & (b[:, 2] <= MINI.width) & (b[:, 1] >= 0) & (b[:, 3] <= MINI.height)).all()


def test_lookalike_group_members_share_a_design():
    soap = [appearance.product_design(i) for i in sorted(group_of(22))]
    assert len({d.shape for d in soap}) == 1 and len({d.size for d in soap}) == 1
    assert len({d.base for d in soap}) == 3  # told apart by colour only
    labels = [appearance.label_texture(appearance.product_design(i)).astype(float) for i in (28, 29, 5)]
    same_group = np.abs(labels[0] - labels[1]).mean()
    other = np.abs(labels[0] - labels[2]).mean()
    assert same_group < other / 2


def test_paper_preset_mirrors_the_papers_split():
    specs = world_specs(PRESETS["paper"], seed=0)
    train = list(specs["train"].values())
    assert [s.difficulty for s in train].count("simple") == 2
    assert [s.difficulty for s in train].count("medium") == 5
    assert [s.difficulty for s in train].count("hard") == 5
    arrangement = list(specs["test_arrangement"].values())
    assert sorted(s.difficulty for s in arrangement) == ["hard", "medium", "simple"]
    train_homes = {s.home for s in train}
    assert all(s.arrangement == 2 and s.home in train_homes for s in arrangement)
    apartment = list(specs["test_apartment"].values())
    assert sorted(s.difficulty for s in apartment) == ["hard", "simple"]
    assert not {s.home for s in apartment} & train_homes


def test_cli_world_and_stats(tiny_world_path, tmp_path):
    world = json.loads((tiny_world_path / "world.json").read_text())
    assert world["preset"] == "tiny" and world["width"] == 96
    splits = json.loads((tiny_world_path / "splits.json").read_text())
    assert list(splits) == ["train", "validation", "test_arrangement", "test_apartment"]
    tiny = PRESETS["tiny"]
    views = tiny.product_azimuths * len(tiny.product_elevations)
    assert len(list((tiny_world_path / "products" / "red_cup").glob("*.png"))) == views
    runner = CliRunner()
    # running again keeps the scans (resume) and refuses another world in the same folder
    before = _digest(tiny_world_path / "Home_101_1")
    again = ["make-world", "--preset", "tiny", "--out", str(tiny_world_path), "--width", "96", "--height", "54"]
    assert runner.invoke(app, again).exit_code == 0
    assert _digest(tiny_world_path / "Home_101_1") == before
    other = runner.invoke(app, ["make-world", "--preset", "small", "--out", str(tiny_world_path)])
    assert other.exit_code == 2 and "holds another world" in other.output
    result = runner.invoke(app, ["world-stats", str(tiny_world_path), "--out", str(tmp_path), "--tasks", "30"])
    assert result.exit_code == 0, result.output
    stats = json.loads((tmp_path / "stats.json").read_text())
    assert {r["scan"] for r in stats["scans"]} == set(
        json.loads(json.dumps(sum((list(v) for v in splits.values()), [])))
    )
    for r in stats["scans"]:
        assert 0 <= r["turn_360"] <= r["random_walk_125"] <= 1
        assert r["share_without_depth"] == 0  # every view has some depth reading
    assert "no depth" in result.output and "SPEC" not in result.output
    assert (tmp_path / "contact_sheet.png").stat().st_size > 1000
    assert all((tmp_path / f"map_{s}.png").is_file() for s in (r["scan"] for r in stats["scans"]))


def test_unknown_preset_is_refused(tmp_path):
    result = CliRunner().invoke(app, ["make-world", "--preset", "huge", "--out", str(tmp_path / "w")])
    assert result.exit_code == 2 and "unknown preset 'huge'" in result.output


def test_world_stats_without_a_complete_scan_gives_the_cache_features_error(tiny_world_path, tmp_path):
    folder = tmp_path / "partial"
    (folder / "Home_101_1" / "jpg_rgb").mkdir(parents=True)  # a scan folder without annotations.json
    (folder / "instance_id_map.txt").write_text((tiny_world_path / "instance_id_map.txt").read_text())
    result = CliRunner().invoke(app, ["world-stats", str(folder), "--out", str(tmp_path / "stats")])
    assert result.exit_code == 2 and "Traceback" not in result.output
    message = f"{folder}: no scan folders (Home_001_1/annotations.json, ...); check the path."
    assert " ".join(result.output.split()) == f"Error: {message}"
    with pytest.raises(AvosError) as error:
        _scans_to_build(open_world(folder), None)  # what cache-features says there
    assert str(error.value) == message


def held_out(specs: dict) -> dict:
    return {split: specs[split] for split in ("validation", "test_arrangement", "test_apartment")}


def test_enlarged_presets_add_training_scans_only():
    paper, x4 = world_specs(PRESETS["paper"], 0), world_specs(PRESETS["paper-x4"], 0)
    assert held_out(x4) == held_out(paper)  # equal specs make equal bytes (test_same_seed_gives_byte_identical_scans)
    assert set(paper["train"]) < set(x4["train"]) and len(x4["train"]) == 4 * len(paper["train"]) == 48
    validation = list(paper["validation"].values())
    assert sorted(s.difficulty for s in validation) == ["hard", "hard", "medium", "medium", "simple", "simple"]
    homes = {s.home for split in paper.values() for s in split.values()}
    assert {s.home for s in x4["train"].values()} - homes == set(range(118, 130))  # numbered after every other home
    assert not {s.home for s in validation if s.arrangement == 1} & {s.home for s in x4["train"].values()}
    small = world_specs(resolve_preset("small", train_arrangements=3, extra_train_homes=2), 0)
    assert held_out(small) == held_out(world_specs(PRESETS["small"], 0))
    assert "Home_101_5" in small["train"] and small["train"]["Home_113_5"].scale == PRESETS["small"].scale
    with pytest.raises(AvosError, match="--train-arrangements 8: input should be less than or equal to 7"):
        resolve_preset("paper", train_arrangements=8)


def test_an_enlarged_world_writes_the_presets_validation_and_test_scans_byte_for_byte(tiny_world_path, tmp_path):
    out = tmp_path / "enlarged"
    for scan in ("Home_101_1", "Home_102_1"):  # kept, as scans copied from a world of the same preset are
        shutil.copytree(tiny_world_path / scan, out / scan)
    args = ["make-world", "--preset", "tiny", "--out", str(out), "--width", "96", "--height", "54",
            "--train-arrangements", "2", "--extra-train-homes", "1"]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    splits = json.loads((out / "splits.json").read_text())
    # a further arrangement (4: 2 and 3 are the test's and validation's) of each home; homes after the test home 103
    assert list(splits["train"]) == ["Home_101_1", "Home_101_4", "Home_102_1", "Home_102_4", "Home_104_1",
                                     "Home_104_4", "Home_105_1", "Home_105_4", "Home_106_1", "Home_106_4"]  # fmt: skip
    base = json.loads((tiny_world_path / "splits.json").read_text())
    assert held_out(splits) == held_out(base)
    for scan in (s for split in held_out(base).values() for s in split):
        assert _digest(out / scan) == _digest(tiny_world_path / scan), scan
    assert _digest(out / "Home_101_4") != _digest(tiny_world_path / "Home_101_3")  # each arrangement its own
    # another seed in a folder holding this world's scans: refused, scan by scan, before anything is rendered
    other = tmp_path / "other"
    shutil.copytree(tiny_world_path / "Home_101_1", other / "Home_101_1")
    result = CliRunner().invoke(app, ["make-world", "--preset", "tiny", "--out", str(other), "--seed", "1"])
    assert result.exit_code == 2 and "Home_101_1: this scan was made with other settings" in result.output
