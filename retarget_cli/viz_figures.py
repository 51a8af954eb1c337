"""Figures for papers: the session's data drawn with matplotlib as PNG and SVG (``--figures DIR``).

The only module that imports matplotlib. Figures are ``matplotlib.figure.Figure`` objects made
without pyplot (no global state; rendered by the Agg canvas for PNG and the SVG backend for SVG),
one style for all of them (``STYLE``): one column of a two-column paper wide (``COLUMN_IN`` = 3.5
in), 7-8 pt text, every axis named with its unit, legends outside the data (below the axes), log
axes where the data span a decade or more, one colour per meaning (``COLOURS``).

Builders return ``{name: Figure}`` and take plain data (numpy arrays in radians, the commands' JSON
payloads), so tests read each figure's data back (axes limits, line data) against the command's
``--json`` output:

- ``compare_figures(result)``: ``slices_example_<n>`` (the paper's figs 3 and 10: the learned offset
  o_j(x) (rad) along each operator angle through example n, for the joint it corrects most),
  ``width_vs_correction`` (fig 4: each stored term's reach (rad) against its correction |a_i| (rad)),
  ``front_<y>_vs_<x>`` (each family's sweep points and Pareto front, one per plane of
  ``compare.FRONT_PLANES`` whose metrics were measured: without intended poses, the far-change planes).
- ``study_figures(payload)``: ``success_and_time`` (fig 6: success % of attempts with Wilson 95%
  intervals and time of successful grasps (s) with t 95% intervals, per condition and kernel).
- ``sweep_figures(rows, summary)``: ``error_per_method`` (a box per method of the ranking error
  across the corpus's cells, its session count under its name).

``write_figures(folder, figures)`` renders every figure to bytes first and then writes each file
atomically (temporary file beside it, then rename): an error leaves no half-written file.
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import matplotlib

matplotlib.use("Agg")  # no display: figures are files

from matplotlib.figure import Figure  # noqa: E402

#: Width of one column of a two-column paper (inches) and the PNG resolution.
COLUMN_IN = 3.5
DPI = 300
FORMATS = ("png", "svg")

STYLE: dict[str, Any] = {
    "font.size": 7.5, "axes.titlesize": 7.5, "axes.labelsize": 7.5, "xtick.labelsize": 7, "ytick.labelsize": 7,
    "legend.fontsize": 7, "legend.frameon": False, "axes.spines.top": False, "axes.spines.right": False,
    "axes.linewidth": 0.6, "lines.linewidth": 1.2, "lines.markersize": 3.5, "xtick.major.width": 0.6,
    "ytick.major.width": 0.6, "axes.grid": True, "grid.linewidth": 0.3, "grid.alpha": 0.5,
    "svg.fonttype": "none", "svg.hashsalt": "retarget", "savefig.dpi": DPI,
}

#: One colour per meaning across every figure (Okabe-Ito, readable by colour-blind readers).
COLOURS: dict[str, str] = {
    "prior": "#7f7f7f", "fixed-width": "#0072B2", "fixed-curvature": "#D55E00", "global-offset": "#009E73",
    "batch-ridge": "#CC79A7", "example": "#000000", "matched-curvature": "#56B4E9",
    "matched-acceleration": "#E69F00", "first-kernel": "#999933",
}
#: Line styles of the fixed widths computed to match a fixed curvature (compare.RIVAL_ROLES).
ROLE_STYLES = {"": "-", "matched-curvature": "--", "matched-acceleration": ":", "first-kernel": "-."}

#: A decade or more between the smallest and largest positive value: the axis is logarithmic.
LOG_SPAN = 10.0


def styled(builder: Any) -> Any:
    """Run a figure builder inside the house style (rcParams are read as artists are made)."""
    import functools

    @functools.wraps(builder)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with matplotlib.rc_context(STYLE):
            return builder(*args, **kwargs)
    return wrapper


def colour_of(kind: str, role: str = "") -> str:
    return COLOURS.get(role) or COLOURS.get(kind, "#333333")


def new_figure(height_in: float, width_in: float = COLUMN_IN) -> Figure:
    """An empty figure in the house style, laid out by matplotlib's constrained layout (nothing clipped)."""
    with matplotlib.rc_context(STYLE):
        return Figure(figsize=(width_in, height_in), layout="constrained")


def wants_log(values: Sequence[float] | np.ndarray) -> bool:
    """Whether values span a decade or more (positive finite ones only; fewer than two: no)."""
    v = np.asarray([x for x in np.ravel(np.asarray(values, dtype=float)) if math.isfinite(x) and x > 0])
    return v.size >= 2 and float(v.max()) / float(v.min()) >= LOG_SPAN


def _legend_below(fig: Figure, ax: Any, columns: int = 2) -> None:
    """The figure's legend under the axes, outside the data (constrained layout makes room)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=columns)


def _short(label: str) -> str:
    """A method label for a legend: ``fixed-width w=4.917 (matched curvature)`` stays, shorter words."""
    return label.replace("fixed-width", "fixed width").replace("fixed-curvature", "fixed curvature")


# ----------------------------------------------------------------------------- compare-kernels

#: Headline roles drawn in the per-function figures (slices, width vs correction), in legend order.
SLICE_ROLES = ("fixed-curvature", "matched-curvature", "fixed-width", "global-offset")
#: At most this many examples get a slice figure: the first, the largest correction, the last.
SLICED_EXAMPLES = 3


def compare_figures(result: Any) -> dict[str, Figure]:
    """Every compare-kernels figure of a ``compare.ComparisonResult`` (see the module docstring)."""
    figures = {}
    for n in sliced_examples(result):
        figures[f"slices_example_{n}"] = slice_figure(result, n)
    figures["width_vs_correction"] = width_figure(result)
    for d in result.fronts:  # a plane with nothing measured (no intended poses: no visited error) is left out
        if any(getattr(m, d.y) is not None and getattr(m, d.x) is not None for m in result.metrics):
            figures[f"front_{d.y}_vs_{d.x}"] = front_figure(result, d.y, d.x)
    return figures


def sliced_examples(result: Any) -> list[int]:
    """Example numbers that get a slice figure: the first, the one asking the largest correction, the last."""
    from .compare import correction_sizes_of

    numbers = [int(n) for n in result.problem.example_indices]
    if not numbers:
        return []
    largest = numbers[int(np.argmax(correction_sizes_of(result.problem)))]
    return list(dict.fromkeys([numbers[0], largest, numbers[-1]]))[:SLICED_EXAMPLES]


def _headline_methods(result: Any) -> list[Any]:
    by_label = {m.spec.label: m for m in result.methods}
    return [by_label[result.headline[role]] for role in SLICE_ROLES
            if result.headline.get(role) in by_label]


@styled
def slice_figure(result: Any, example: int, span: float = 1.0, steps: int = 81) -> Figure:
    """Figs 3 and 10: the learned offset o_j (rad) of each headline method along each operator angle
    through example ``example`` (number), for the joint j the example corrects most; the example's
    own correction is the black point. One panel per angle, the other angles held at the example's."""
    from .compare import offset_targets, slice_through
    from .config import OPERATOR_ANGLES

    p = result.problem
    i = [int(n) for n in p.example_indices].index(int(example))
    wanted = offset_targets(p)[i]
    joint = int(np.nanargmax(np.abs(np.where(np.isfinite(wanted), wanted, 0.0))))
    fig = new_figure(4.0)
    axes = fig.subplots(2, 2, sharey=True)
    methods = _headline_methods(result)
    with matplotlib.rc_context(STYLE):
        for axis, ax in enumerate(axes.ravel()):
            values, poses = slice_through(p.example_x[i], axis, span, steps)
            ax.axhline(0.0, color=COLOURS["prior"], linewidth=0.8, label="prior (no offset)")
            for m in methods:
                ax.plot(values, m.final.predict(poses)[:, joint], color=colour_of(m.spec.kind, m.spec.role),
                        linestyle=ROLE_STYLES.get(m.spec.role, "-"), label=_short(m.spec.label))
            ax.plot([p.example_x[i, axis]], [wanted[joint]], "o", color=COLOURS["example"],
                    label=f"example {example}: its correction")
            ax.set_xlim(values[0], values[-1])
            ax.set_xlabel(f"{OPERATOR_ANGLES[axis].replace('_', ' ')} (rad)")
            if axis % 2 == 0:
                ax.set_ylabel(f"offset of {p.joint_names[joint]} (rad)")
        fig.suptitle(f"Slices through example {example}")
        _legend_below(fig, axes[0, 0], 1)
    return fig


@styled
def width_figure(result: Any) -> Figure:
    """Fig 4: each stored term's reach sigma*sqrt(2 ln 10) (rad) against its correction |a_i| (rad)
    for the headline online methods; the fixed-curvature rule reach = sqrt(2 ln 10 |a| / c) as a line."""
    from .compare import REACH_FACTOR, correction_sizes, kernel_reach

    fig = new_figure(2.6)
    ax = fig.subplots()
    sizes_all, reach_all = [], []
    with matplotlib.rc_context(STYLE):
        for m in _headline_methods(result):
            if m.learner is None or m.spec.kind not in ("fixed-width", "fixed-curvature"):
                continue
            size = correction_sizes(m.learner)
            reach = kernel_reach(m.learner, m.spec.kind, size.size)
            ok = np.isfinite(size) & np.isfinite(reach)
            sizes_all.append(size[ok])
            reach_all.append(reach[ok])
            ax.plot(size[ok], reach[ok], "o" if m.spec.kind == "fixed-curvature" else "s", linestyle="none",
                    color=colour_of(m.spec.kind, m.spec.role), label=_short(m.spec.label), markerfacecolor="none")
        sizes = np.concatenate(sizes_all) if sizes_all else np.zeros(0)
        reference = next((m for m in _headline_methods(result) if m.spec.kind == "fixed-curvature"), None)
        if reference is not None and sizes.size:
            grid = np.linspace(0.0, float(sizes.max()) * 1.1, 100)
            ax.plot(grid, REACH_FACTOR * np.sqrt(grid / reference.spec.curvature), color=COLOURS["fixed-curvature"],
                    linewidth=0.8, label=f"rule: reach = sqrt(2 ln 10 |a| / {reference.spec.curvature:g})")
        ax.set_xlim(0.0, float(sizes.max()) * 1.1 if sizes.size else 1.0)
        top = max((float(r.max()) for r in reach_all if r.size), default=1.0)
        ax.set_ylim(0.0, top * 1.1)
        ax.set_xlabel("correction |a_i| (rad)")
        ax.set_ylabel("reach, kernel at 10 % (rad)")
        ax.set_title("Width vs correction: each stored term")
        _legend_below(fig, ax, 1)
    return fig


@styled
def front_figure(result: Any, y: str, x: str) -> Figure:
    """One front plane: each family's sweep points (rivals included) and its Pareto front (a step line
    through the front's points in order of x); x on a log axis when its values span a decade."""
    from .compare import FAMILIES, FAMILY_WORDS, METRIC_UNITS, METRIC_WORDS

    front = next(d for d in result.fronts if (d.y, d.x) == (y, x))
    fig = new_figure(2.6)
    ax = fig.subplots()
    xs = []
    with matplotlib.rc_context(STYLE):
        for family in FAMILIES:
            points = [(getattr(m, x), getattr(m, y), m.label) for m in result.metrics if m.kind == family
                      and getattr(m, x) is not None and getattr(m, y) is not None]
            if not points:
                continue
            px, py, _ = zip(*points)
            xs += list(px)
            colour = COLOURS[family]
            ax.scatter(px, py, s=9, color=colour, alpha=0.6, linewidths=0, label=f"{FAMILY_WORDS[family]} sweep")
            on = {label for label in front.front.get(family, ())}
            fx, fy = zip(*sorted((a, b) for a, b, label in points if label in on)) if on else ((), ())
            ax.plot(fx, fy, color=colour, drawstyle="steps-post", marker="o", markerfacecolor="none", markersize=6,
                    label=f"{FAMILY_WORDS[family]} front")
        if wants_log(xs):
            ax.set_xscale("log")
        ax.set_xlabel(f"{METRIC_WORDS[x]} ({METRIC_UNITS[x]})")
        ax.set_ylabel(f"{METRIC_WORDS[y]} ({METRIC_UNITS[y]})")
        # a column is ~45 title characters wide: longer measure names ("filtered peak offset acceleration") wrap
        ax.set_title("\n".join(textwrap.wrap(f"Pareto fronts: {METRIC_WORDS[y]} against {METRIC_WORDS[x]}", 44)))
        _legend_below(fig, ax)
    return fig


# ----------------------------------------------------------------------------- study


def study_figures(payload: Mapping[str, Any]) -> dict[str, Figure]:
    """Fig 6 from the study's JSON payload (``study.to_json``: one seed's ``kernels`` section)."""
    return {"success_and_time": success_time_figure(payload)}


def _number(value: Any) -> float:
    return float("nan") if value is None else float(value)


@styled
def success_time_figure(payload: Mapping[str, Any]) -> Figure:
    """Success % of attempts (Wilson 95%) and time of successful grasps (s, t 95%) per condition, one
    series per kernel policy, side by side; intervals drawn as computed (a t interval of two grasps
    may reach below 0 s: it is drawn so, not cut)."""
    kernels = payload["kernels"]
    conditions = list(next(iter(kernels.values()))["conditions"])
    fig = new_figure(2.4)
    success_ax, time_ax = fig.subplots(1, 2)
    offsets = np.linspace(-0.15, 0.15, len(kernels)) if len(kernels) > 1 else np.zeros(1)
    base = np.arange(len(conditions), dtype=float)
    with matplotlib.rc_context(STYLE):
        for offset, (kernel, k) in zip(offsets, kernels.items()):
            for ax, key, scale in ((success_ax, "success", 100.0), (time_ax, "time_s", 1.0)):
                mean = np.array([_number(k["conditions"][c][key]["mean"]) for c in conditions]) * scale
                low, high = (np.array([_number(k["conditions"][c][key]["ci95"][j]) for c in conditions]) * scale
                             for j in (0, 1))
                ok = np.isfinite(mean)
                error = np.vstack([mean - low, high - mean])
                error = np.where(np.isfinite(error), error, 0.0)
                ax.errorbar(base[ok] + offset, mean[ok], yerr=error[:, ok], fmt="o", capsize=2, elinewidth=0.8,
                            color=COLOURS.get(kernel, "#333333"), label=kernel.replace("-", " "), gid=f"{key}:{kernel}")
        success_ax.set_ylim(-4.0, 104.0)
        success_ax.set_ylabel("success (% of attempts)")
        time_ax.set_ylabel("time to grasp (s)")
        for ax in (success_ax, time_ax):
            ax.set_xticks(base, [c.replace(" ", "\n") for c in conditions])
            ax.set_xlim(-0.5, len(conditions) - 0.5)
            ax.set_xlabel("condition")
        success_ax.set_title("Success, Wilson 95%")
        time_ax.set_title("Time of successes, t 95%")
        _legend_below(fig, success_ax)
    return fig


# ----------------------------------------------------------------------------- sweep


def sweep_figures(rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]) -> dict[str, Figure]:
    """The corpus's figures from the sweep's rows and ``sweep.summarize`` of them."""
    return {"error_per_method": sweep_box_figure(rows, summary)}


@styled
def sweep_box_figure(rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]) -> Figure:
    """A box per method (summary order) of the ranking error over the corpus's cells: median line,
    quartile box, whiskers to the furthest point within 1.5 IQR; the session count under each name;
    a log axis when the errors span a decade."""
    from .sweep import method_group

    metric = summary["error_metric"]
    values: dict[str, list[float]] = {m["method"]: [] for m in summary["methods"]}
    for r in rows:
        if r.get("error") or not r.get("method"):
            continue
        v = r.get(metric)
        group = method_group(r)
        if group in values and isinstance(v, (int, float)) and math.isfinite(v):
            values[group].append(float(v))
    shown = [m for m in summary["methods"] if values[m["method"]]]
    height = 1.2 + 0.16 * len(shown)
    fig = new_figure(max(2.2, height))
    ax = fig.subplots()
    with matplotlib.rc_context(STYLE):
        ax.set_title("Error per method across the corpus")
        ax.set_xlabel(f"{metric.replace('_', ' ')} (rad)")
        ax.set_ylabel("method (n = sessions)")
        if not shown:  # every row an error row: the figure says so rather than failing the command
            ax.text(0.5, 0.5, "no session measured", transform=ax.transAxes, ha="center", va="center")
            return fig
        data = [values[m["method"]] for m in shown]
        positions = np.arange(len(shown), dtype=float)
        boxes = ax.boxplot(data, positions=positions, orientation="horizontal", widths=0.6, patch_artist=True,
                           showfliers=True, flierprops={"markersize": 2})
        for patch, line, m in zip(boxes["boxes"], boxes["medians"], shown):
            patch.set_facecolor(colour_of(m["kind"], m.get("role", "")))
            patch.set_alpha(0.5)
            patch.set_gid(f"box:{m['method']}")
            line.set_color("#000000")
            line.set_gid(f"median:{m['method']}")
        ax.set_yticks(positions, [f"{_short(m['method'])} (n={m['sessions']})" for m in shown])
        ax.invert_yaxis()
        if wants_log([v for d in data for v in d]):
            ax.set_xscale("log")
    return fig


# ----------------------------------------------------------------------------- writing


def render(figure: Figure, fmt: str) -> bytes:
    """The figure's file as bytes (PNG at ``DPI``; SVG with text as text and no date, so reproducible)."""
    buffer = io.BytesIO()
    with matplotlib.rc_context(STYLE):
        figure.savefig(buffer, format=fmt, metadata={"Date": None} if fmt == "svg" else {"Software": None})
    return buffer.getvalue()


def write_figures(folder: Path, figures: Mapping[str, Figure]) -> list[Path]:
    """Write every figure as ``folder/<name>.png`` and ``.svg``: all rendered first, then each file
    written atomically (``fileio.write_bytes_atomic``). Returns the paths written, in order."""
    from .fileio import write_bytes_atomic

    folder = Path(folder)
    files = {folder / f"{name}.{fmt}": render(fig, fmt) for name, fig in figures.items() for fmt in FORMATS}
    for path, data in files.items():
        write_bytes_atomic(path, data)
    return list(files)


def write_compare_figures(folder: Path, result: Any) -> list[Path]:
    return write_figures(folder, compare_figures(result))


def write_study_figures(folder: Path, payload: Mapping[str, Any]) -> list[Path]:
    return write_figures(folder, study_figures(payload))


def write_sweep_figures(folder: Path, rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]) -> list[Path]:
    return write_figures(folder, sweep_figures(rows, summary))
