"""Output names carry the extension of what is written (``commands/paths.check_output``): a Rerun
recording ``.rrd``, an MCAP log ``.mcap``, a model ``.yaml``, a Parquet table ``.parquet``; any
other name is one line, exit 2, before the work and with nothing written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cli_run import run_cli
from retarget_cli import cli

REPO = Path(__file__).resolve().parents[1]
SAMPLE = str(REPO / "sample_logs" / "herb_unnatural.mcap")

#: (command, arguments before the option, option, a wrong name, the extension expected)
CASES = [
    ("train", [SAMPLE], "--out", "x.json", ".yaml"),
    ("replay", [SAMPLE], "--out", "run.mp4", ".rrd"),
    ("compare-kernels", [SAMPLE], "--out", "c.json", ".rrd"),
    ("study", [], "--out", "study.png", ".rrd"),
    ("sweep", [SAMPLE], "--out", "results.csv", ".parquet"),
    ("sweep", [SAMPLE, "--out", "r.parquet"], "--rrd", "sweep", ".rrd"),
    ("convert", [SAMPLE], "--out", "out.rrd", ".mcap"),
]


@pytest.mark.parametrize("command, before, option, name, expected", CASES)
def test_an_output_with_the_wrong_extension_is_refused_before_the_work(tmp_path, monkeypatch, capsys, command,
                                                                       before, option, name, expected) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(monkeypatch, capsys, command, *before, option, name)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"error: {option} {name}: ") and "Traceback" not in err, err
    assert f"ending in {expected}" in err  # the extension expected, named
    assert list(tmp_path.iterdir()) == []  # refused before anything was made (no cache folder either)


def test_every_option_that_writes_a_file_is_covered() -> None:
    # Each check_output(OUT, "--option", "name.ext") of a command names its kind by that extension:
    # a new one (a new command) needs its row in CASES.
    module_of = {module: name for name, (module, _help, _epilog) in cli.COMMANDS.items()}
    declared = set()
    for source in (REPO / "retarget_cli" / "commands").glob("*.py"):
        for option, example in re.findall(r'check_output\(\w+, "(--[\w-]+)", "[^"]*(\.\w+)"\)', source.read_text()):
            declared.add((module_of.get(source.stem, source.stem), option, example))
    covered = {(command, option, expected) for command, _before, option, _name, expected in CASES}
    assert declared and declared == covered


def test_a_yml_model_name_and_upper_case_extensions_are_accepted(tmp_path) -> None:
    from retarget_cli.commands.paths import check_output

    check_output(tmp_path / "model.yml", "--out", "model.yaml")
    check_output(tmp_path / "RUN.RRD", "--out", "run.rrd")
    check_output(tmp_path / "anything.txt", "--out")  # no kind given: no extension required
    assert list(tmp_path.iterdir()) == []
