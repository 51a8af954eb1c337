"""`retarget --help` (and `inspect` on a log) start without importing heavy libraries."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from retarget_cli.logs.writer import write_session
from retarget_cli.session import SKELETON_JOINTS, Examples, Session

HEAVY = ("rerun", "yourdfpy", "trimesh", "scipy", "matplotlib")

_PROBE = """
import json, sys
from retarget_cli import cli
HEAVY = json.loads(sys.argv[2])
sys.argv = ["retarget", *json.loads(sys.argv[1])]
try:
    cli.main()
except SystemExit as exit:
    code = exit.code
else:
    code = 0
heavy = sorted({name.split(".")[0] for name in sys.modules} & set(HEAVY))
commands = sorted(name for name in sys.modules if name.startswith("retarget_cli.commands."))
print("PROBE", json.dumps({"code": code, "heavy": heavy, "numpy": "numpy" in sys.modules, "commands": commands}))
"""


def _probe(*args: str) -> dict:
    command = [sys.executable, "-c", _PROBE, json.dumps(list(args)), json.dumps(HEAVY)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    line = next(l for l in result.stdout.splitlines() if l.startswith("PROBE "))
    return json.loads(line[len("PROBE "):])


def test_help_leaves_heavy_libraries_unimported():
    # The root help lists the commands from cli.COMMANDS without importing any command module or
    # numpy: that is what keeps `retarget --help` within 2.5x of `import typer`
    # (benchmarks/bench_startup.py measures the ratio).
    assert _probe("--help") == {"code": 0, "heavy": [], "numpy": False, "commands": []}


def test_a_command_help_imports_only_that_command():
    probe = _probe("train", "--help")
    assert probe["code"] == 0 and probe["heavy"] == []
    assert "retarget_cli.commands.train" in probe["commands"]
    assert not {"retarget_cli.commands.replay", "retarget_cli.commands.compare", "retarget_cli.commands.study"} & set(
        probe["commands"])


def test_root_help_lists_every_command_with_its_whole_line():
    from retarget_cli import cli

    result = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "--help"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0
    for name, (_module, help_text, _epilog) in cli.COMMANDS.items():
        assert f"{name}" in result.stdout
        # the whole line, not click's 45-character cut ending in "..."
        assert " ".join(help_text.split()) in " ".join(result.stdout.split())


def test_flags_show_no_value_placeholder():
    result = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "replay", "--help"], capture_output=True,
                            text=True, timeout=120, env={**__import__("os").environ, "COLUMNS": "120"})
    assert result.returncode == 0
    assert "--stepwise" in result.stdout and "<bool>" not in result.stdout
    assert "<path>" in result.stdout  # options that take a value still say what


def test_inspect_leaves_heavy_libraries_unimported(tmp_path):
    rng = np.random.default_rng(0)
    session = Session(source="x", times_ns=np.arange(30, dtype=np.int64) * 33_333_333, joint_names=SKELETON_JOINTS,
                      positions=rng.normal(size=(30, len(SKELETON_JOINTS), 3)), examples=Examples.empty())
    path = tmp_path / "s.mcap"
    write_session(path, session)
    probe = _probe("inspect", str(path), "--json")
    assert probe["code"] == 0 and probe["heavy"] == []
