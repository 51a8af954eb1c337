"""Terminal output shared by the commands: tables, progress bars, JSON.

Tables and progress go to stderr when ``--json`` sends JSON to stdout, so scripts can pipe it.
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

T = TypeVar("T")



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


stdout = PageConsole()
stderr = PageConsole(stderr=True)


def console(json_mode: bool = False) -> Console:
    """Where human-readable output goes: stderr when stdout carries JSON."""
    return stderr if json_mode else stdout


#: |x| below this prints as 0: float rounding noise (a residual of 1e-16 rad after an exact fit).
ROUNDING_NOISE = 1e-12


def print_table(title: str, columns: Sequence[str], rows: Iterable[Sequence[Any]], json_mode: bool = False) -> None:
    """A table whose cells never break inside a number or a name.

    Each column is as wide as its widest cell (a header may wrap between its words). A table wider
    than the console is printed as several tables side by side in time, not squeezed: each carries
    the first (key) column and as many further columns as fit, the later ones titled
    ``(continued)``. Only a single column wider than the whole console wraps, between words.
    """
    out = console(json_mode)
    cells = [[format_value(v) for v in row] for row in rows]
    natural = [max([_longest_word(str(header))] + [len(row[i]) for row in cells if i < len(row)])
               for i, header in enumerate(columns)]
    for part, group in enumerate(_column_groups(natural, out.width)):
        table = Table(title=title if part == 0 else "(continued)", title_justify="left")
        fixed = sum(natural[i] + _CELL_FRAME for i in group) + 1 <= out.width
        for i in group:
            # min_width = the widest cell: rich then never wraps a cell, only a header between words.
            # A group that cannot fit (one very wide text column) lets rich wrap that text between words.
            exact = natural[i] if fixed or i == 0 else None
            table.add_column(str(columns[i]), overflow="fold", min_width=exact, max_width=exact)
        group_cells = [[row[i] if i < len(row) else "" for i in group] for row in cells]
        if fixed and len(group_cells) > _FAST_ROWS and _print_long(out, table, group_cells, [natural[i] for i in group]):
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


def _column_groups(widths: Sequence[int], page: int) -> list[list[int]]:
    """Split column indices into groups whose tables fit ``page`` columns; every group starts
    with column 0 (the key that names the row)."""
    if not widths:
        return [[]]
    key = widths[0] + _CELL_FRAME + 1
    groups: list[list[int]] = [[0]]
    used = key
    for i in range(1, len(widths)):
        need = widths[i] + _CELL_FRAME
        if used + need > page and len(groups[-1]) > 1:
            groups.append([0])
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
