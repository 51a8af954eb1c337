"""Terminal output shared by the commands: tables, progress bars, JSON.

With ``--json`` (every command) stdout carries one JSON document and nothing else; tables are not
printed (their numbers are in the JSON), and notes, warnings and progress go to stderr.
Printing is a safe point for a stop signal: a Ctrl-C that a library swallowed earlier stops the
command at its next line of output or progress step (``interrupts.check``).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from rich.console import Console, ConsoleDimensions
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from . import interrupts
from .errors import clipped

T = TypeVar("T")

#: characters of one printed text (a note, a warning, a summary) at most; longer ones are cut, saying their
#: length. Summaries run to a few thousand characters; a name quoted from a file can be 100,000.
MAX_PRINTED_TEXT = 5_000



OFF_TERMINAL_WIDTH = 160


class PageConsole(Console):
    """A rich Console whose page width is decided each time it is used, not when it is made.

    rich fixes a console's width when it is constructed (from ``COLUMNS`` if set then), and these two
    consoles are made once per process, so a width read at import would outlive a later ``COLUMNS``
    (an in-process caller, a test). The width is ``COLUMNS`` when set, else the terminal's, else
    ``OFF_TERMINAL_WIDTH``: off a terminal rich would assume 80 columns and fold the per-example
    tables, and logs and pipes read better unwrapped.
    """

    @property
    def size(self) -> ConsoleDimensions:
        height = super().size.height
        columns = os.environ.get("COLUMNS", "")
        if columns.isdigit() and int(columns) > 0:
            return ConsoleDimensions(int(columns), height)
        if self.is_terminal:
            return ConsoleDimensions(shutil.get_terminal_size().columns, height)
        return ConsoleDimensions(OFF_TERMINAL_WIDTH, height)

    def print(self, *objects: Any, **kwargs: Any) -> None:
        interrupts.check()  # a swallowed Ctrl-C stops the command here, not after minutes more work
        # A note quoting a 100,000-character name from a file took rich over a minute to wrap (fuzz
        # mutant #1087, `convert` of a BVH): text is bounded here, once for every note and warning.
        objects = tuple(clipped(o, MAX_PRINTED_TEXT) if isinstance(o, str) else o for o in objects)
        super().print(*objects, **kwargs)


stdout = PageConsole()
stderr = PageConsole(stderr=True)


def console(json_mode: bool = False) -> Console:
    """Where human-readable output goes: stderr when stdout carries JSON."""
    return stderr if json_mode else stdout


#: |x| below this prints as 0: float rounding noise (a residual of 1e-16 rad after an exact fit).
ROUNDING_NOISE = 1e-12


def print_table(title: str, columns: Sequence[str], rows: Iterable[Sequence[Any]], json_mode: bool = False,
                keys: int = 1) -> None:
    """A table whose cells never break inside a number or a name, and are never cut off.

    Each column is as wide as its widest cell (a header may wrap between its words). A table wider
    than the console is printed as several tables one after the other, not squeezed: each carries
    the first ``keys`` (key) columns that name the row and as many further columns as fit, the later
    ones titled ``(continued)``. A piece that still does not fit (a long text cell, long row names)
    wraps its widest text between words, down to each column's longest word; rich never crops it.

    ``json_mode`` (a command's ``--json``): nothing is printed. One rule for every command: stdout
    carries the JSON document alone, stderr only notes, warnings and progress; the tables' numbers
    are in the JSON.
    """
    if json_mode:
        return
    out = console(json_mode)
    cells = [[format_value(v) for v in row] for row in rows]
    keys = max(1, min(keys, len(columns)))
    natural = [max([_longest_word(str(header))] + [len(row[i]) for row in cells if i < len(row)])
               for i, header in enumerate(columns)]
    floors = [max([_longest_word(str(header))] + [_longest_word(row[i]) for row in cells if i < len(row)])
              for i, header in enumerate(columns)]
    for part, group in enumerate(_column_groups(natural, out.width, keys)):
        table = Table(title=title if part == 0 else "(continued)", title_justify="left")
        widths = _fit([natural[i] for i in group], [floors[i] for i in group], out.width)
        for i, width in zip(group, widths):
            # width = the widest cell (or what fits, never under the longest word): rich then wraps a
            # cell only between words and never crops the table.
            table.add_column(str(columns[i]), overflow="fold", width=width)
        group_cells = [[row[i] if i < len(row) else "" for i in group] for row in cells]
        # long tables whose cells all fit whole: body lines written directly (rich takes ~3 ms a row)
        fits = all(width >= natural[i] for i, width in zip(group, widths))
        if fits and len(group_cells) > _FAST_ROWS and _print_long(out, table, group_cells, [natural[i] for i in group]):
            continue
        for row in group_cells:
            table.add_row(*row)
        out.print(table)


#: Tables longer than this print their body lines directly (rich lays out ~3 ms per row: 10,000
#: training rows took half a minute), checked against rich's own rendering of the first row.
_FAST_ROWS = 200
_MARKUP = re.compile(r"\[[a-zA-Z#/@]|:\S+?:|[^\x20-\x7e]")  # what rich would interpret or measure specially


def _print_long(out: Console, table: Table, rows: list[list[str]], widths: list[int]) -> bool:
    """Print ``table`` (columns defined, no rows) with ``rows`` as rich would, its body lines
    written directly: rich renders the title, header and first row, and every later row is the
    same ``│ cell │`` line with plain, padded cells. False (nothing printed) when a cell holds
    text rich would interpret (markup, emoji codes, wide characters) or the first row's line differs."""
    if any(_MARKUP.search(cell) for row in rows for cell in row):
        return False
    table.add_row(*rows[0])
    with out.capture() as capture:
        out.print(table)
    lines = capture.get().split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    line = lambda row: "│ " + " │ ".join(c.ljust(w) for c, w in zip(row, widths)) + " │"  # noqa: E731
    if len(lines) < 2 or lines[-2] != line(rows[0]):
        return False
    body = "\n".join(line(row) for row in rows[1:])
    out.file.write("\n".join(lines[:-1]) + "\n" + body + "\n" + lines[-1] + "\n")
    out.file.flush()
    return True


#: What rich's default table adds around a cell's text: one space each side and one border.
_CELL_FRAME = 3


def _longest_word(text: str) -> int:
    return max((len(word) for word in text.split()), default=0)


#: A column is never folded narrower than this (a number, 4 significant digits with sign and exponent).
_NARROWEST = 12


def _fit(widths: Sequence[int], floors: Sequence[int], page: int) -> list[int]:
    """Column widths that fit ``page``: the widest column narrowed one character at a time, first
    down to its floor (its longest word: text wraps between words); if the words alone are wider
    than the page (a long path), the widest column then folds inside its words, never below
    ``_NARROWEST`` characters (the page may be too small for that)."""
    widths = list(widths)
    for limits in (list(floors), [min(f, _NARROWEST) for f in floors]):
        while sum(widths) + _CELL_FRAME * len(widths) + 1 > page:
            slack = [w - f for w, f in zip(widths, limits)]
            i = max(range(len(widths)), key=lambda k: (slack[k] > 0, widths[k] if slack[k] > 0 else 0))
            if slack[i] <= 0:
                break
            widths[i] -= 1
    return widths


def _column_groups(widths: Sequence[int], page: int, keys: int = 1) -> list[list[int]]:
    """Split column indices into groups whose tables fit ``page`` columns; every group starts
    with the ``keys`` key columns (those that name the row)."""
    if not widths:
        return [[]]
    head = list(range(min(keys, len(widths))))
    key = sum(widths[i] + _CELL_FRAME for i in head) + 1
    groups: list[list[int]] = [list(head)]
    used = key
    for i in range(len(head), len(widths)):
        need = widths[i] + _CELL_FRAME
        if used + need > page and len(groups[-1]) > len(head):
            groups.append(list(head))
            used = key
        groups[-1].append(i)
        used += need
    return groups


def format_value(value: Any) -> str:
    """A number as a table shows it: 4 significant digits, rounding noise as 0, NaN as '-'."""
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        if abs(value) < ROUNDING_NOISE:
            return "0"
        return f"{value:.4g}"
    return str(value)


def progress(items: Iterable[T], total: int | None, description: str, json_mode: bool = False) -> Iterator[T]:
    """Wrap an iterable in a progress bar on stderr (quiet when stderr is not a terminal)."""
    bar = Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=stderr, transient=True, disable=not sys.stderr.isatty(),
    )
    with bar:
        task = bar.add_task(description, total=total)
        for item in items:
            interrupts.check()
            yield item
            bar.advance(task)


def config_label(config: Any) -> str:
    """How a command names its robot config: the config file (preset) it loaded, and the robot's
    name when they differ, e.g. ``herb_unnatural (robot herb)``.

    ``RobotConfig.name`` is the robot's name, shared by presets such as ``herb_unnatural`` that
    extend ``herb``; printing it alone would hide which preset (priors, kernel defaults) was used.
    """
    preset = Path(str(config.path)).stem
    return config.name if preset == config.name else f"{preset} (robot {config.name})"


def emit_json(payload: Any) -> None:
    """Print ``payload`` as JSON on stdout (NaN becomes null, numpy values become numbers)."""
    interrupts.check()
    print(json.dumps(_jsonable(payload), indent=2, sort_keys=False))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
