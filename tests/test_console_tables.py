"""Tables never break inside a number or a name, at 80 and 120 columns and piped (issue 13).

The check is independent of the table code: it parses the rendered text (rich's box characters)
and looks for a cell continued on the next line where the two pieces join into a number, and for
lines wider than the page.
"""

from __future__ import annotations

import io
import re
import sys

import pytest
from rich.console import Console

from retarget_cli import cli, console
from retarget_cli.console import print_table

NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d*)?")
SAMPLE = "sample_logs/herb_unnatural.mcap"


def _pages(width: int) -> tuple[Console, Console]:
    def make(stderr: bool) -> Console:
        return Console(file=io.StringIO(), width=width, force_terminal=False, color_system=None, stderr=stderr)
    return make(False), make(True)


def split_numbers(text: str) -> list[str]:
    """Every cell that a table continued on the next line where the two pieces form one number,
    and every cell rich cut short with an ellipsis."""
    splits = []
    previous: list[str] | None = None
    for line in text.splitlines():
        if not line.startswith("│"):
            previous = None
            continue
        cells = [cell.strip() for cell in line.strip("│").split("│")]
        splits += [cell for cell in cells if "…" in cell]
        if previous is not None and len(previous) == len(cells) and cells[0] == "":
            for above, below in zip(previous, cells):
                if above and below and NUMBER.fullmatch(above + below) and not NUMBER.fullmatch(below):
                    splits.append(above + "|" + below)
                elif above and below and re.search(r"[\d.]$", above) and re.match(r"[\d.eE]", below):
                    splits.append(above + "|" + below)
        previous = cells
    return splits


def _run(monkeypatch, width: int, *args: str) -> str:
    out, err = _pages(width)
    monkeypatch.setattr(console, "stdout", out)
    monkeypatch.setattr(console, "stderr", err)
    monkeypatch.setattr(sys, "argv", ["retarget", *args])
    cli.main()
    return out.file.getvalue() + err.file.getvalue()


def test_the_checker_finds_a_number_split_by_a_narrow_column():
    page = Console(file=io.StringIO(), width=80, color_system=None)
    from rich.table import Table

    table = Table()
    table.add_column("#")
    table.add_column("value", max_width=4, overflow="fold")
    table.add_column("cut", max_width=4)
    table.add_row("1", "-1.188", "1234567")
    page.print(table)
    assert split_numbers(page.file.getvalue()) == ["123…", "-1.1|88"]


@pytest.mark.parametrize("width", [40, 80, 120, 160])
def test_a_wide_table_is_split_into_column_groups_that_fit(monkeypatch, width):
    out, err = _pages(width)
    monkeypatch.setattr(console, "stdout", out)
    values = [-0.7623, 1.113e-16, 2.767, 123456.7, float("nan"), 0.0584]
    columns = ["method name", *[f"metric_number_{i} (rad/rad^2)" for i in range(len(values))]]
    rows = [[f"fixed-width_w{k}", *[v * (k + 1) for v in values]] for k in range(3)]
    print_table("A table wider than the page", columns, rows)
    text = out.file.getvalue()
    assert max(len(line) for line in text.splitlines()) <= width
    assert split_numbers(text) == []
    for k in range(3):  # every name and number whole on one line, each row key repeated per group
        assert f"fixed-width_w{k}" in text
        for v in values[:4] + values[5:]:
            expected = "0" if abs(v * (k + 1)) < 1e-12 else f"{v * (k + 1):.4g}"
            assert re.search(rf"│ {re.escape(expected)} +│", text), expected
    assert "1.113e-16" not in text and "e-16" not in text  # rounding noise prints as 0


@pytest.mark.parametrize("width", [80, 120, 160])  # 160: what a pipe gets (console.OFF_TERMINAL_WIDTH)
@pytest.mark.parametrize("command", [
    ("train", SAMPLE, "--out", "{tmp}/model.yaml"),
    ("inspect", SAMPLE),
    ("compare-kernels", SAMPLE, "--out", "{tmp}/c.rrd", "--widths", "1,4", "--curvature", "2"),
], ids=["train", "inspect", "compare-kernels"])
def test_command_tables_keep_numbers_whole(monkeypatch, tmp_path, width, command):
    args = [part.format(tmp=tmp_path) for part in command]
    text = _run(monkeypatch, width, *args)
    assert "┏" in text  # a table was printed
    too_wide = [line for line in text.splitlines() if len(line) > width]
    assert too_wide == []
    assert split_numbers(text) == []


def test_the_page_width_follows_columns_set_after_import(monkeypatch, capsys):
    # rich fixes a console's width when it is made; the CLI's two consoles are made once per process,
    # so an in-process run after COLUMNS changes (a notebook, another test) must still get its page.
    for columns, expected in (("97", 97), ("", 160), ("41", 41)):
        if columns:
            monkeypatch.setenv("COLUMNS", columns)
        else:
            monkeypatch.delenv("COLUMNS", raising=False)
        for page in (console.stdout, console.stderr):  # captured: not a terminal
            assert page.width == expected
        console.stdout.print("x" * 300)
        assert [len(line) for line in capsys.readouterr().out.splitlines()] == [expected] * (300 // expected) + [
            300 % expected]


def test_a_long_table_prints_exactly_what_rich_prints(capsys, monkeypatch) -> None:
    """Tables past ``_FAST_ROWS`` rows write their body lines directly (10,000 training rows took rich
    half a minute): the text must be rich's own, byte for byte, including rows rich would treat
    specially (markup-like brackets), which fall back to rich."""
    monkeypatch.setenv("COLUMNS", "120")
    rows = [(i, i * 0.25, 1.0 / (i + 1), "width capped at max_width" if i % 7 == 0 else "") for i in range(250)]
    odd = rows + [(250, 1.0, 2.0, "limits [0.5, 1.0]")]
    for table in (rows, odd):
        print_table("Training", ("#", "t (s)", "|r| before (rad)", "notes"), table)
        fast = capsys.readouterr().out
        monkeypatch.setattr(console, "_FAST_ROWS", 10**9)
        print_table("Training", ("#", "t (s)", "|r| before (rad)", "notes"), table)
        slow = capsys.readouterr().out
        monkeypatch.setattr(console, "_FAST_ROWS", 200)
        assert fast == slow and fast.count("\n") > 250


def test_a_printed_note_quoting_a_100000_character_name_is_bounded(tmp_path, monkeypatch, capsys):
    """Fuzz mutant #1087: `convert` of a BVH whose joint is named with 100,000 characters read fine (joints
    are found by structure) and then spent over a minute in rich wrapping the note that quotes the name.
    Every printed text is now cut to console.MAX_PRINTED_TEXT characters, saying its length."""
    import sys
    from pathlib import Path

    from retarget_cli import console

    sys.path.insert(0, str(Path(__file__).parent))
    from cli_run import run_cli

    long = "N" * 100_000
    clip = Path(__file__).parent / "data" / "world" / "bvh" / "cmu_01_01_cgspeed.bvh"
    renamed = tmp_path / "long.bvh"
    renamed.write_text(clip.read_text().replace("JOINT LeftForeArm", f"JOINT LeftForeArm{long}"))
    monkeypatch.setenv("COLUMNS", "200")
    code, out, err = run_cli(monkeypatch, capsys, "convert", renamed, "--out", tmp_path / "out.mcap")
    assert code == 0, err[-300:]
    assert (tmp_path / "out.mcap").is_file()
    assert len(out + err) < 100_000  # the name was not printed whole
    console.stdout.print("x" * 20_000)
    printed = capsys.readouterr().out.replace("\n", "")
    assert "... (20000 characters)" in printed and len(printed) < console.MAX_PRINTED_TEXT + 40
