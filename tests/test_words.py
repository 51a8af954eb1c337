"""Words people can read (issue 23): every printed term is in the README's Glossary, summaries cannot
read as a contradiction, and every corpus statistic carries its number of sessions."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import pytest
from cli_run import run_cli

from retarget_cli import console

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_logs" / "herb_unnatural.mcap"
KERNELS = ("fixed-width", "fixed-curvature")
#: Words the issue found explained nowhere; printed in notes and titles, not only in headers.
NAMED_IN_THE_ISSUE = ("NI at 10%", "unfocus sd", "leniency", "partial eta^2", "x_b", "J1..J4 on both branches",
                      "err/curv", "far_change", "reach")


def glossary_terms() -> set[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Glossary\n", 1)[1].split("\n## ", 1)[0]
    return {t.lower() for t in re.findall(r"`([^`]+)`", section)}


def term(header: str) -> str:
    """A header as the glossary names it: units in parentheses, kernel names and margins left out."""
    text = re.sub(r"\([^)]*\)", "", str(header).replace("\\", ""))
    for kernel in KERNELS:
        text = text.replace(kernel, "")
    text = re.sub(r"m=\d+%|^\d+% (?=interval)", "", text.strip())
    text = re.sub(r"\s+", " ", text).strip(" ,:")
    text = re.sub(r" %$", "", text)
    return text.lower()


def spy_tables(monkeypatch, record) -> None:
    """Call ``record(title, columns, rows, options)`` for every table a command prints, then print it:
    ``console.print_table`` replaced there and in every module that imported it already."""
    import importlib
    import sys

    from retarget_cli import cli

    for module, _help, _epilog in cli.COMMANDS.values():  # imported now: each binds the real function,
        importlib.import_module(f"retarget_cli.commands.{module}")  # replaced below, restored after
    real = console.print_table

    def spy(title, columns, rows, json_mode=False, **options):
        rows = [list(r) for r in rows]
        record(str(title), [str(c) for c in columns], rows, options)
        return real(title, columns, rows, json_mode, **options)

    monkeypatch.setattr(console, "print_table", spy)
    for name, module in list(sys.modules.items()):
        if name.startswith("retarget_cli.") and getattr(module, "print_table", None) is real:
            monkeypatch.setattr(module, "print_table", spy)


def _collect(monkeypatch) -> list[tuple[str, list[str], list[list]]]:
    seen: list[tuple[str, list[str], list[list]]] = []
    spy_tables(monkeypatch, lambda title, columns, rows, options: seen.append((title, columns, rows)))
    return seen


def _sweep_rows() -> list[dict]:
    rows = []
    for session, err in (("a", 0.3), ("b", 0.2), ("c", 0.4)):
        for kind, width, curvature, e, k in (("prior", None, None, 0.6, 0.0), ("fixed-width", 4.0, None, err, 3.0),
                                             ("fixed-curvature", None, 2.0, err * 0.9, 3.1)):
            if session == "c" and kind == "fixed-width":
                continue  # one method measured on fewer sessions than the others
            label = {"prior": "prior", "fixed-width": "fixed-width w=4", "fixed-curvature": "fixed-curvature c=2"}[kind]
            rows.append({"session": session, "robot": "herb", "prior": "unnatural", "kind": kind, "role": "",
                         "method": label, "width": width, "curvature": curvature, "visited_error": e,
                         "max_curvature": k, "error": None})
    return rows


def test_every_printed_header_and_summary_row_is_in_the_glossary(monkeypatch, capsys, tmp_path):
    seen = _collect(monkeypatch)
    monkeypatch.chdir(tmp_path)
    for args in (("inspect", SAMPLE), ("train", SAMPLE, "--out", tmp_path / "m.yaml"), ("audit", SAMPLE),
                 ("compare-kernels", SAMPLE, "--out", tmp_path / "c.rrd", "--widths", "1,4", "--curvatures", "2"),
                 ("replay", SAMPLE, "--prior-only", "--out", tmp_path / "r.rrd"),
                 ("convert", SAMPLE, "--out", tmp_path / "c.mcap"),
                 ("make-sample", tmp_path / "samples", "--duration", "20"),
                 ("study", "--users", "2", "--attempts", "1", "--seeds", "0-1", "--out", tmp_path / "s.rrd")):
        code, _out, err = run_cli(monkeypatch, capsys, *args)
        assert code == 0, (args, err)
    from retarget_cli import sweep
    from retarget_cli.commands.sweep import _print_summary

    rows = _sweep_rows()
    _print_summary(sweep.summarize(rows), rows)
    capsys.readouterr()
    known = glossary_terms()
    missing = set()
    for title, columns, rows in seen:
        words = [term(c) for c in columns]
        if columns[1:] == ["value"] or (columns and columns[0] == "") or title.startswith("replay"):
            words += [term(r[0]) for r in rows if r and str(r[0]).strip()]  # a summary's row names
        missing |= {w for w in words if w and w not in known and w != "#"}
    assert not missing, f"printed but not in the README Glossary: {sorted(missing)}"
    assert not {t for t in NAMED_IN_THE_ISSUE if t.lower() not in known}


def test_every_median_in_the_sweep_table_says_how_many_sessions_it_is_over(monkeypatch, capsys):
    from retarget_cli import sweep
    from retarget_cli.commands.sweep import _print_summary

    monkeypatch.setenv("COLUMNS", "250")
    seen = _collect(monkeypatch)
    rows = _sweep_rows()
    _print_summary(sweep.summarize(rows), rows)
    capsys.readouterr()
    title, columns, table = seen[0]
    counts = {"prior": 3, "fixed-width w=4": 2, "fixed-curvature c=2": 3}  # sessions each was measured on
    for row in table:
        for cell in row[2:]:
            if cell != "-":
                assert cell.endswith(f" n={counts[row[0]]}"), (row[0], cell)
    assert "n=sessions" in title
