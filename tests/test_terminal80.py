"""Every command's tables at 80 columns (issue 23): no line wider than the page, no cell cut off (each
row ends with its border), and every piece of a table continued below repeats the key columns that
name its rows (study's failures keep `condition`).

The check reads the rendered text (rich's box characters), independently of the table code; which
columns are keys comes from the tables the commands asked for (a spy on ``console.print_table``).
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest
from rich.console import Console

from retarget_cli import cli, console
from test_words import spy_tables

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_logs" / "herb_unnatural.mcap"
PAGE = 80
ENDS = {"┏": "┓", "┃": "┃", "┡": "┩", "│": "│", "└": "┘"}


def pieces(text: str) -> list[tuple[bool, list[str]]]:
    """Each rendered table: (titled "(continued)", its header cells with wrapped words joined)."""
    lines = text.splitlines()
    out = []
    for n, line in enumerate(lines):
        if not line.startswith("┏"):
            continue
        header: list[list[str]] = []
        for row in lines[n + 1:]:
            if not row.startswith("┃"):
                break
            cells = [c.strip() for c in row.strip()[1:-1].split("┃")]
            header = [h + [c] for h, c in zip(header, cells)] if header else [[c] for c in cells]
        out.append((n > 0 and lines[n - 1].strip() == "(continued)", [" ".join(w for w in h if w) for h in header]))
    return out


def render(monkeypatch, *args) -> tuple[str, list[tuple[str, list[str], int]]]:
    asked: list[tuple[str, list[str], int]] = []
    spy_tables(monkeypatch, lambda title, columns, rows, options: asked.append((title, columns,
                                                                                 options.get("keys", 1))))
    pages = [Console(file=io.StringIO(), width=PAGE, force_terminal=False, color_system=None, stderr=e)
             for e in (False, True)]
    monkeypatch.setattr(console, "stdout", pages[0])
    monkeypatch.setattr(console, "stderr", pages[1])
    monkeypatch.setattr(sys, "argv", ["retarget", *map(str, args)])
    try:
        cli.main()
    except SystemExit as exc:
        assert exc.code in (0, None)
    return pages[0].file.getvalue() + pages[1].file.getvalue(), asked


def check(text: str, asked: list[tuple[str, list[str], int]]) -> None:
    lines = text.splitlines()
    # a suggested command stays on one line (soft wrap), so that it pastes into a shell as printed
    assert max(len(line) for line in lines if "retarget " not in line) <= PAGE
    for line in lines:
        if line[:1] in ENDS:
            assert line.rstrip().endswith(ENDS[line[0]]), f"cut off: {line!r}"
    found = pieces(text)
    assert len([p for p in found if not p[0]]) == len(asked)  # one uncontinued piece per table asked for
    table = -1
    for continued, header in found:
        table += 0 if continued else 1
        _title, columns, keys = asked[table]
        assert header[:keys] == [" ".join(c.split()) for c in columns[:keys]], (columns, header)


@pytest.mark.parametrize("args", [
    ("inspect", SAMPLE),
    ("train", SAMPLE, "--out", "{tmp}/model.yaml"),
    ("audit", SAMPLE, "--side-effect", "0.01"),
    ("compare-kernels", SAMPLE, "--out", "{tmp}/c.rrd"),
    ("replay", SAMPLE, "--prior-only", "--out", "{tmp}/r.rrd"),
    ("convert", SAMPLE, "--out", "{tmp}/c.mcap"),
    ("make-sample", "{tmp}/samples", "--duration", "20"),
    ("study", "--users", "3", "--attempts", "1", "--seeds", "0-1", "--out", "{tmp}/s.rrd"),
], ids=lambda a: a[0])
def test_every_commands_tables_fit_80_columns_whole_with_their_keys(monkeypatch, tmp_path, args):
    monkeypatch.chdir(tmp_path)
    text, asked = render(monkeypatch, *[str(a).format(tmp=tmp_path) for a in args])
    assert asked
    check(text, asked)
    if args[0] == "study":
        conditions = [p for p in pieces(text) if p[1][:2] == ["kernel", "condition"]]
        assert len(conditions) >= 2  # the failures table was continued, and kept its condition
    if args[0] == "compare-kernels":
        assert any(p[1][-1] == "fronts" for p in pieces(text))


def test_sweeps_tables_fit_80_columns_whole_with_their_keys(monkeypatch):
    from retarget_cli import sweep
    from retarget_cli.commands.sweep import _print_summary
    from test_words import _sweep_rows

    rows = _sweep_rows()
    summary = sweep.summarize(rows)
    asked: list = []
    spy_tables(monkeypatch, lambda title, columns, table_rows, options: asked.append((title, columns,
                                                                                       options.get("keys", 1))))
    page = Console(file=io.StringIO(), width=PAGE, force_terminal=False, color_system=None)
    monkeypatch.setattr(console, "stdout", page)
    _print_summary(summary, rows)
    text = page.file.getvalue()
    check(text, asked)
    assert any(p[1][:2] == ["method", "reference"] for p in pieces(text) if p[0])  # paired table continued
