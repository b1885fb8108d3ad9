"""``bard-lab world check FILE [--plot OUT.png]``: the loader's rules from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bard_lab.cli import main
from bard_lab.world import WORLDS_DIR

ROOT = Path(__file__).parents[1]


def test_a_shipped_world_by_name_is_ok(capsys):
    assert main(["world", "check", "lshape"]) == 0
    out = capsys.readouterr().out
    assert out == ("lshape: ok (10 places: 4 offices, 6 corners (1 inside); doors 85 mm; "
                   "nearest door to a corner 100 mm (rule: 100); corridor 130 mm)\n")


@pytest.mark.parametrize("path", [
    *sorted(WORLDS_DIR.glob("*.json")),
    ROOT / "data" / "worlds" / "calibration_wall.json",
    ROOT / "tests" / "fixtures" / "worlds" / "lshape_stub.json",
])
def test_every_shipped_world_file_and_fixture_is_ok(capsys, path):
    assert main(["world", "check", str(path)]) == 0
    assert capsys.readouterr().out.startswith(f"{path}: ok (")


def test_the_lowered_clearance_is_said(capsys):
    assert main(["world", "check", "bard"]) == 0
    assert "nearest door to a corner 83 mm (rule: 80, set by min_door_clearance_mm; the " \
           "kit's is 100)" in capsys.readouterr().out


def test_a_calibration_world_has_no_block(capsys):
    path = ROOT / "data" / "worlds" / "calibration_wall.json"
    assert main(["world", "check", str(path)]) == 0
    assert capsys.readouterr().out == (
        f"{path}: ok (1 wall, no places (no block: only the walls are checked))\n")


def broken(tmp_path: Path) -> Path:
    data = json.loads((WORLDS_DIR / "lshape.json").read_text())
    data["places"][0]["door"]["width_mm"] = 120            # 101: the gap is 85 mm
    data["places"][3]["door"]["centre"] = [590, 415]       # 102: 9.5 mm off its gap's middle
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(data))
    return path


def test_every_problem_is_printed_numbered(tmp_path, capsys):
    path = broken(tmp_path)
    assert main(["world", "check", str(path)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{path}: 2 problems"
    assert lines[1].startswith("  1. mine.json: places[0] (office 101) door.width_mm is 120 ")
    assert lines[1].endswith("is 85.0 mm wide: set width_mm to 85")
    assert lines[2].startswith("  2. mine.json: places[3] (office 102) door.centre [590, 415] "
                               "is 9.5 mm from the middle")
    assert lines[2].endswith("set centre to [599.5, 415]")
    assert len(lines) == 3


def test_plot_draws_a_good_world_and_a_broken_one(tmp_path, capsys):
    good = tmp_path / "good.png"
    assert main(["world", "check", "tblock", "--plot", str(good)]) == 0
    assert good.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = tmp_path / "bad.png"
    assert main(["world", "check", str(broken(tmp_path)), "--plot", str(bad)]) == 1
    assert bad.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"picture: {bad}" in capsys.readouterr().out


def test_a_file_that_is_not_a_world(tmp_path, capsys):
    path = tmp_path / "notes.json"
    path.write_text("{ not json")
    assert main(["world", "check", str(path), "--plot", str(tmp_path / "x.png")]) == 1
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: 1 problem\n  1. notes.json: not valid JSON")
    path.write_text(json.dumps({"name": "x", "walls": []}))
    assert main(["world", "check", str(path), "--plot", str(tmp_path / "x.png")]) == 1
    out = capsys.readouterr().out
    assert "missing field 'places'" in out and "(no picture:" in out
    assert not (tmp_path / "x.png").exists()


def test_usage_errors_exit_2(tmp_path, capsys):
    assert main(["world", "check", str(tmp_path / "none.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["world", "check", "atlantis"]) == 2
    assert "unknown world 'atlantis'; shipped worlds: bard" in capsys.readouterr().err
    assert main(["world", "check", "bard", "--plot", str(tmp_path / "x.txt")]) == 2
    assert "--plot wants a .png" in capsys.readouterr().err
    assert main(["world", "check", "bard", "--plot", str(tmp_path / "no" / "x.png")]) == 2
    assert "does not exist" in capsys.readouterr().err
    for argv in (["world"], ["world", "check"], ["world", "look", "bard"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2


def test_the_tutorial_in_docs_worlds_md_is_what_the_command_prints(tmp_path, capsys, monkeypatch):
    text = (ROOT / "docs" / "worlds.md").read_text()
    data = json.loads(text.split("```json\n", 1)[1].split("```", 1)[0])
    monkeypatch.chdir(tmp_path)
    Path("two_offices.json").write_text(json.dumps(data))
    assert main(["world", "check", "two_offices.json"]) == 0
    assert capsys.readouterr().out.splitlines()[0] in text
    # step 5: door 1 on solid wall, door 2 80 mm wide, corner B left out
    step = json.loads(json.dumps(data))
    del step["places"][2]
    step["places"][0]["door"]["centre"] = [200, 430]
    step["places"][2]["door"]["width_mm"] = 80
    Path("step.json").write_text(json.dumps(step))
    assert main(["world", "check", "step.json"]) == 1
    first = capsys.readouterr().out.splitlines()
    step["places"][0]["door"]["centre"] = [322.5, 430]
    step["places"][2]["door"]["width_mm"] = 85
    Path("step.json").write_text(json.dumps(step))
    assert main(["world", "check", "step.json"]) == 1
    second = capsys.readouterr().out.splitlines()
    assert len(first) == 3 and len(second) == 2
    for line in first + second:
        assert line in text, line
