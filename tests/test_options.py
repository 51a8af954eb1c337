"""Consistent options (issue 23): lists plural with the old spelling accepted and noted, hints for
near-misses, one `--json` rule, suggested commands that run as printed, and replay refusing an
implicit ./model.yaml trained on another log."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest
from cli_run import run_cli

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_logs"
UNNATURAL = SAMPLES / "herb_unnatural.mcap"


def test_compare_kernels_takes_curvatures_and_the_old_curvature_with_a_note(monkeypatch, capsys, tmp_path):
    runs = {}
    for option in ("--curvatures", "--curvature"):
        code, out, err = run_cli(monkeypatch, capsys, "compare-kernels", UNNATURAL, "--out", tmp_path / "c.rrd",
                                 "--json", "--widths", "4", option, "1,2")
        assert code == 0, err
        runs[option] = (json.loads(out)["sweep"]["curvatures"], err)
    assert runs["--curvatures"][0] == runs["--curvature"][0] == [1.0, 2.0]
    assert "note: --curvature is now --curvatures" in runs["--curvature"][1]
    assert "--curvature is now" not in runs["--curvatures"][1]
    code, _out, err = run_cli(monkeypatch, capsys, "compare-kernels", UNNATURAL, "--out", tmp_path / "c.rrd",
                              "--curvatures", "1", "--curvature", "2")
    assert code == 2 and err.strip().splitlines() == [
        "error: --curvature and --curvatures: give the sweep once, as --curvatures"]


@pytest.mark.parametrize("value, hint", [("0-4", True), ("0,3", True), ("-3", False), ("x", False)])
def test_study_seed_with_a_range_points_to_seeds(monkeypatch, capsys, tmp_path, value, hint):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(monkeypatch, capsys, "study", "--seed", value)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1
    assert lines[0].startswith(f"error: --seed must be a whole number >= 0, got {value!r}")
    assert (f"use --seeds {value}" in lines[0]) == hint
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [
    ("inspect", UNNATURAL),
    ("train", UNNATURAL, "--out", "{tmp}/model.yaml"),
    ("audit", UNNATURAL),
    ("compare-kernels", UNNATURAL, "--out", "{tmp}/c.rrd", "--widths", "4", "--curvatures", "2"),
    ("convert", UNNATURAL, "--out", "{tmp}/c.mcap"),
    ("make-sample", "{tmp}/samples", "--duration", "20"),
], ids=lambda a: a[0])
def test_json_prints_no_table_anywhere_in_any_command(monkeypatch, capsys, tmp_path, args):
    """One rule: with --json stdout is the JSON alone and stderr has notes and progress, no table."""
    monkeypatch.setenv("COLUMNS", "200")
    code, out, err = run_cli(monkeypatch, capsys, *[str(a).format(tmp=tmp_path) for a in args], "--json")
    assert code == 0, err
    json.loads(out)
    assert not any(mark in err for mark in "┏┃━┡│└"), err


def _suggested(text: str) -> list[list[str]]:
    line = next(line for line in text.splitlines() if "see the session without them: " in line)
    command = line.split("see the session without them: ", 1)[1]
    return [shlex.split(part) for part in command.split(" && ")]


def test_audits_suggested_command_runs_as_printed(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "model.yaml").write_text("a model of the user's that the suggestion must not replace")
    code, out, _err = run_cli(monkeypatch, capsys, "audit", UNNATURAL, "--side-effect", "0.01")
    assert code == 0
    commands = _suggested(out)
    assert [c[:2] for c in commands] == [["retarget", "train"], ["retarget", "replay"]]
    assert str(UNNATURAL) in commands[1] and "--drop" in commands[1]
    for command in commands:
        code, _o, err = run_cli(monkeypatch, capsys, *command[1:])
        assert code == 0, (command, err)
    assert (tmp_path / "run.rrd").stat().st_size > 100_000
    assert (tmp_path / "model.yaml").read_text().startswith("a model of the user's")


def test_trains_suggested_command_names_its_session_and_model_and_runs(monkeypatch, capsys, tmp_path):
    from test_compare import write_up_session

    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.mcap"
    write_up_session(bad, example_errors={3: {3: 0.35}})
    code, out, err = run_cli(monkeypatch, capsys, "train", bad, "--out", tmp_path / "mine.yaml")
    assert code == 0, err
    (command,) = _suggested(out)
    assert command == ["retarget", "replay", str(bad), "--model", str(tmp_path / "mine.yaml"), "--drop", "3",
                       "--out", "run.rrd"]
    code, _o, err = run_cli(monkeypatch, capsys, *command[1:])
    assert code == 0, err
    assert (tmp_path / "run.rrd").is_file()


def test_replay_refuses_an_implicit_model_of_another_log_unless_model_names_it(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    code, _o, err = run_cli(monkeypatch, capsys, "train", SAMPLES / "herb_natural.mcap")
    assert code == 0, err
    code, out, err = run_cli(monkeypatch, capsys, "replay", UNNATURAL, "--out", tmp_path / "r.rrd")
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        f"error: model.yaml: trained on another log ({SAMPLES / 'herb_natural.mcap'}), not {UNNATURAL}; "
        "pass --model model.yaml to replay it on this log anyway, or --prior-only"]
    assert not (tmp_path / "r.rrd").exists()
    code, _o, err = run_cli(monkeypatch, capsys, "replay", UNNATURAL, "--model", "model.yaml", "--out",
                            tmp_path / "r.rrd")
    assert code == 0, err
    code, _o, err = run_cli(monkeypatch, capsys, "replay", SAMPLES / "herb_natural.mcap", "--out", tmp_path / "n.rrd")
    assert code == 0, err  # its own log: taken without --model, as before
