"""`retarget sweep CORPUS... --out results.parquet [--grid GRID.yaml] [--workers N] [--scheduler ADDRESS]
[--cache DIR] [--json] [--rrd OUT.rrd] [--strict]`.

compare-kernels over a whole corpus of sessions on Dask (``retarget_cli/sweep.py``): parse, start or
connect to the cluster, delegate, print progress (stderr), the summary table (or one JSON document
with ``--json``), and write the Parquet table and the optional corpus recording (``viz_sweep.py``).
Heavy imports (dask, pyarrow, rerun) stay inside ``run``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, List, Optional

import typer

from .. import __version__
from ..errors import RetargetError
from .common import SWEEP_STRICT_HELP, strict_option
from .paths import figures_option

EPILOG = (
    "CORPUS: session files, folders (searched for every format the reader reads) and glob patterns. "
    "Without --grid every session gets compare-kernels' own methods (the prior, sweeps of fixed widths and "
    "fixed curvatures spanning the session's corrections, the fixed widths matched to the config's curvature, "
    "the global offset, batch ridge) under the prior its log records. "
    "Stages: extract (one task per session: read once, cached under --cache keyed by the log's sha256, "
    "the config's hash and the tool version), evaluate (one task per session x block of methods, about "
    "a second each), aggregate (one Parquet table, sorted: the same corpus gives the same bytes). "
    "A session that cannot be read or trained is a row with its error; so is, with --strict, a damaged "
    "log (without it the log is evaluated and its damage warned about); a re-run with the same cache "
    "reuses every cell already done and says how many. Exit 0 when the table was written (even with "
    "error rows), 2 on bad input."
)


def run(
    corpus: List[str] = typer.Argument(..., metavar="CORPUS...", help="Session files, folders or glob patterns."),
    out: Path = typer.Option(..., "--out", "-o", help="Parquet table to write (one row per session x prior x method)."),
    grid: Optional[Path] = typer.Option(
        None, "--grid", help="YAML naming methods (kinds with widths/curvatures), and optionally configs, priors "
        "and learner settings to cross. Default: compare-kernels' methods.", show_default=False),
    workers: Optional[int] = typer.Option(
        None, "--workers", "-w", help="Worker processes of the local Dask cluster (default: the machine's cores). "
        "Ignored with --scheduler.", show_default=False),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Address of a running Dask scheduler (tcp://HOST:PORT); default: a local "
        "cluster started and stopped by the command.", show_default=False),
    cache: Optional[Path] = typer.Option(
        None, "--cache", help="Cache folder (extracted sessions, evaluated cells). Default: OUT's name + "
        "'.cache' beside it. On a cluster it must be a path every worker sees.", show_default=False),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON document (summary, counts, provenance) on "
                                  "stdout instead of the tables."),
    rrd: Optional[Path] = typer.Option(
        None, "--rrd", help="Also write the corpus view: per-session points on the error-vs-curvature plane, "
        "each family's front, the distribution per method.", show_default=False),
    strict: bool = strict_option(SWEEP_STRICT_HELP),
    figures: Optional[Path] = figures_option("a box plot per method of the ranking error across sessions"),
) -> None:
    """Run compare-kernels over a corpus of sessions as Dask tasks; write one Parquet table."""
    from .. import interrupts, sweep
    from ..console import console, emit_json
    from .paths import check_output, make_folder

    check_output(out, "--out", "results.parquet")
    check_output(rrd, "--rrd", "sweep.rrd")
    if figures is not None:
        make_folder(figures, "--figures")
    if workers is not None and workers < 1:
        raise RetargetError(f"--workers must be a whole number >= 1, got {workers}")
    sessions = sweep.find_sessions(corpus)
    the_grid = sweep.load_grid(grid)
    cache_dir = cache or out.with_name(out.name + ".cache")
    make_folder(cache_dir, "--cache")
    n_workers = workers or os.cpu_count() or 1
    where = scheduler or f"local cluster of {n_workers} worker process{'es' if n_workers > 1 else ''}"
    say = console(json_out)
    say.print(f"sweep: {len(sessions)} session file(s) on {where}; cache {cache_dir}", markup=False)
    client = cluster = None
    try:
        # Started and closed whole (a Ctrl-C waits for it), its workers never seeing the terminal's Ctrl-C.
        with interrupts.deferred(), interrupts.signals_blocked():
            client, cluster = sweep.connect(scheduler, n_workers)
        with _Bars() as bars:
            result = sweep.run_sweep(client, sessions, the_grid, cache_dir, bars.callbacks(), strict)
    finally:
        with interrupts.deferred():
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    provenance = {**result.provenance, "scheduler": scheduler or "local", "cache": str(cache_dir)}
    tab = sweep.table(result.rows, {**result.provenance})
    sweep.write_parquet(out, tab)
    summary = sweep.summarize(result.rows)
    if rrd is not None:
        from ..viz_sweep import write_sweep

        write_sweep(rrd, result.rows, summary, provenance)
    if figures is not None:  # matplotlib is imported only when figures are asked for
        from .. import viz_figures

        viz_figures.write_sweep_figures(figures, result.rows, summary)
    counts = {"sessions": result.sessions, "extracted": result.extracted, "extract_reused": result.extract_reused,
              "cells": result.cells, "cells_reused": result.cells_reused, "error_rows": result.errors,
              "rows": len(result.rows), "seconds": round(result.seconds, 3)}
    reused = (f"reused {result.cells_reused} of {result.cells} cells and {result.extract_reused} of "
              f"{result.extracted + result.extract_reused} extracted sessions from the cache")
    if json_out:
        say.print(reused, markup=False)
        emit_json({"tool": f"retarget {__version__}", "out": str(out), "rrd": None if rrd is None else str(rrd),
                   "counts": counts, "summary": summary, "errors": _errors(result.rows), "provenance": provenance})
        return
    _print_summary(summary, result.rows)
    say.print(f"{reused}; {result.errors} error row(s); {len(result.rows)} rows in {result.seconds:.1f} s", markup=False)
    say.print(f"wrote {out}" + (f" and {rrd}" if rrd else ""), markup=False)


def _errors(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{"session": r.get("session"), "method": r.get("method"), "error": r["error"]} for r in rows if r.get("error")]


def _print_summary(summary: dict[str, Any], rows: list[dict[str, Any]]) -> None:
    from ..console import print_table, stdout
    from ..sweep import SUMMARY_METRICS

    def cell(stats: dict[str, Any]) -> str:
        if stats["median"] is None:
            return "-"
        return f"{stats['median']:.3g} [{stats['q25']:.3g}, {stats['q75']:.3g}] n={stats['n']}"

    print_table(f"sweep: per method across sessions, median [IQR] n=sessions measured (medians over few sessions "
                f"are rough); ranking error {summary['error_metric']}",
                ("method", "sessions") + SUMMARY_METRICS,
                [(m["method"], m["sessions"], *(cell(m["metrics"][k]) for k in SUMMARY_METRICS))
                 for m in summary["methods"]])
    if summary["matched_curvature"]:
        print_table("fixed curvature against the fixed-width rival of nearest achieved curvature (per session)",
                    ("method", "wins", "losses", "ties", "rivals", "rival/own curvature (median)"),
                    [(m["method"], m["wins"], m["losses"], m["ties"],
                      ", ".join(f"{k} x{v}" for k, v in sorted(m["rivals"].items())),
                      f"{m['rival_curvature_ratio_median']:.3g}") for m in summary["matched_curvature"]])
    if summary["paired_tests"]:
        def interval(t: dict[str, Any]) -> str:
            lo, hi = t["ci"]
            return "-" if lo is None else f"[{lo:.3g}, {hi:.3g}] ({100 * t['ci_level']:.0f}%)"

        print_table(f"paired across sessions: {summary['error_metric']} difference (method - reference)",
                    ("method", "reference", "n", "median", "interval", "method better", "reference better",
                     "sign p", "Wilcoxon p"),
                    [(t["method"], t["reference"], t["n"], _number(t["median_difference"]), interval(t),
                      t["method_better"], t["reference_better"], _number(t["sign_test_p"]), _number(t["wilcoxon_p"]))
                     for t in summary["paired_tests"]], keys=2)
    errors = _errors(rows)
    for e in errors[:10]:
        stdout.print(f"error row: {e['error']}", markup=False)
    if len(errors) > 10:
        stdout.print(f"... and {len(errors) - 10} more error rows (column 'error' of the table)", markup=False)


def _number(value: Any) -> float:
    return float("nan") if value is None else float(value)


class _Bars:
    """Progress per stage on stderr: bars on a terminal, one line per finished stage otherwise."""

    def __enter__(self) -> "_Bars":
        import sys

        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from ..console import stderr

        self.tty = sys.stderr.isatty()
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                            console=stderr, transient=False, disable=not self.tty)
        self.bar.__enter__()
        self.tasks: dict[str, Any] = {}
        self.done: dict[str, int] = {}
        self.totals: dict[str, int] = {}
        return self

    def __exit__(self, *exc: Any) -> None:
        self.bar.__exit__(*exc)
        if not self.tty and exc[0] is None:
            from ..console import stderr

            for stage in self.tasks:
                stderr.print(f"{stage}: {self.done[stage]}/{self.totals[stage]} tasks done", markup=False)

    def callbacks(self) -> Any:
        from ..sweep import Progress

        def start(stage: str, total: int) -> None:
            self.tasks[stage] = self.bar.add_task(stage, total=total)
            self.done[stage], self.totals[stage] = 0, total

        def total(stage: str, value: int) -> None:
            self.totals[stage] = value
            self.bar.update(self.tasks[stage], total=value)

        def advance(stage: str, n: int) -> None:
            self.done[stage] += n
            self.bar.advance(self.tasks[stage], n)

        return Progress(start, total, advance)
