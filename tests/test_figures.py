"""`--figures DIR` (issue 23): the paper's figures as PNG and SVG, read back against the command's JSON.

Each test runs the real command in-process with ``--json --figures DIR`` and keeps the figures the
command drew (a spy on ``viz_figures``'s builder returns the real builder's figures unchanged), then
reads the data back from the matplotlib objects (line data, scatter offsets, error bars, boxes, axis
scales) and compares it with the JSON the same run printed. Where the JSON holds no curve (the
learned offsets along a slice) the test retrains the offset from the JSON's examples with its own
NORMA (CONVENTIONS section 1), not with the project's learner.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli

from retarget_cli import viz_figures

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "sample_logs"
REACH = math.sqrt(2.0 * math.log(10.0))


def _spy(monkeypatch, name: str) -> list[dict]:
    """Keep what ``viz_figures.<name>`` returns when the command calls it (the real figures)."""
    kept: list[dict] = []
    real = getattr(viz_figures, name)

    def spy(*args, **kwargs):
        kept.append(real(*args, **kwargs))
        return kept[-1]

    monkeypatch.setattr(viz_figures, name, spy)
    return kept


def _check_files(folder: Path, names) -> None:
    for name in names:
        png, svg = folder / f"{name}.png", folder / f"{name}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
        root = ET.fromstring(svg.read_bytes())
        assert root.tag.endswith("svg"), svg
    leftovers = [p.name for p in folder.iterdir() if p.name.startswith(".")]
    assert not leftovers, leftovers  # no partial file left behind


def _check_readable(figure) -> None:
    """Column width, and every text (titles, axis names, ticks, legend) inside the figure: nothing clipped."""
    assert figure.get_figwidth() == pytest.approx(viz_figures.COLUMN_IN)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    drawn = figure.get_tightbbox(canvas.get_renderer())  # inches: every artist drawn, texts included
    assert drawn.x0 >= -0.01 and drawn.y0 >= -0.01, drawn
    assert drawn.x1 <= figure.get_figwidth() + 0.01 and drawn.y1 <= figure.get_figheight() + 0.01, drawn
    titles = [t.get_text() for ax in figure.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label)]
    assert all(text for text in titles[1:3]), titles  # the first axes names both its axes


def _lines(ax) -> dict[str, object]:
    return {line.get_label(): line for line in ax.get_lines()}


# ----------------------------------------------------------------------------- compare-kernels


def _norma(X: np.ndarray, Y: np.ndarray, width_of, eta: float, lam: float):
    """Online NORMA in CONVENTIONS order (residual, decay, append) -> o(P) for poses P (N, 4)."""
    centres, coefs, widths = [], [], []

    def offset(P: np.ndarray) -> np.ndarray:
        out = np.zeros((len(P), Y.shape[1]))
        for c, a, w in zip(centres, coefs, widths):
            out += np.exp(-0.5 * w * ((P - c) ** 2).sum(axis=1))[:, None] * a[None, :]
        return out

    for x, y in zip(X, Y):
        r = y - offset(x[None, :])[0]
        coefs = [(1.0 - eta * lam) * a for a in coefs]
        centres.append(x)
        coefs.append(eta * r)
        widths.append(width_of(eta * r))
    return offset


def test_compare_kernels_figures_match_its_json(monkeypatch, capsys, tmp_path):
    kept = _spy(monkeypatch, "compare_figures")
    folder = tmp_path / "figures"  # created by the command
    code, out, err = run_cli(monkeypatch, capsys, "compare-kernels", SAMPLES / "herb_unnatural.mcap",
                             "--out", tmp_path / "c.rrd", "--json", "--figures", folder,
                             "--widths", "0.25,1,4,16", "--curvatures", "0.5,2,8")
    assert code == 0, err
    doc = json.loads(out)
    figures = kept[0]
    _check_files(folder, figures)
    for fig in figures.values():
        _check_readable(fig)

    methods = {m["label"]: m for m in doc["methods"]}
    settings = doc["settings"]
    X = np.array(doc["examples"]["x"])
    Y = np.array(doc["examples"]["offset_targets"], dtype=float)
    assert np.isfinite(Y).all()  # the sample names every joint in every example
    c = methods[doc["headline"]["fixed-curvature"]]["curvature"]
    w = methods[doc["headline"]["fixed-width"]]["width"]
    eta, lam = settings["learning_rate"], settings["regularization"]
    truth = {
        "fixed curvature": _norma(X, Y, lambda a: min(c / np.linalg.norm(a), settings["max_width"]), eta, lam),
        "fixed width": _norma(X, Y, lambda a: w, eta, lam),
    }
    labels = {"fixed curvature": f"fixed curvature c={c:g}", "fixed width": f"fixed width w={w:g}"}

    # slices (figs 3/10): the first example, the largest correction, the last
    numbers = doc["examples"]["indices"]
    largest = numbers[int(np.argmax(np.linalg.norm(Y, axis=1)))]
    assert sorted(n for n in figures if n.startswith("slices_")) == sorted(
        {f"slices_example_{n}" for n in (numbers[0], largest, numbers[-1])})
    for n in (numbers[0], largest):
        i = numbers.index(n)
        joint = int(np.argmax(np.abs(Y[i])))
        fig = figures[f"slices_example_{n}"]
        assert f"example {n}" in fig.get_suptitle()
        for axis, ax in enumerate(fig.axes[:4]):
            lines = _lines(ax)
            if axis % 2 == 0:
                assert doc["joint_names"][joint] in ax.get_ylabel() and "(rad)" in ax.get_ylabel()
            assert "(rad)" in ax.get_xlabel()
            point = lines[f"example {n}: its correction"]
            assert point.get_xdata()[0] == pytest.approx(X[i, axis])
            assert point.get_ydata()[0] == pytest.approx(Y[i, joint])
            for family, offset in truth.items():
                line = lines[labels[family]]
                t = np.asarray(line.get_xdata())
                assert t[0] == pytest.approx(X[i, axis] - 1.0) and t[-1] == pytest.approx(X[i, axis] + 1.0)
                poses = np.repeat(X[i][None, :], t.size, axis=0)
                poses[:, axis] = t
                np.testing.assert_allclose(line.get_ydata(), offset(poses)[:, joint], atol=1e-9)
            assert ax.get_xlim() == pytest.approx((X[i, axis] - 1.0, X[i, axis] + 1.0))

    # width vs correction (fig 4): reach from the JSON, |a| by the rule and the first correction
    ax = figures["width_vs_correction"].axes[0]
    first = doc["sweep"]["correction_sizes"][0]
    drawn = 0
    for label, line in _lines(ax).items():
        if label.startswith("rule"):
            continue
        method = methods[label.replace("fixed curvature", "fixed-curvature").replace("fixed width", "fixed-width")]
        reach = np.array([r for r in method["reach"] if r is not None])
        np.testing.assert_allclose(line.get_ydata(), reach, rtol=1e-12)
        sizes = np.asarray(line.get_xdata())
        assert sizes[0] == pytest.approx(first)  # a_1 = eta * r_1 = the first correction, any width
        if method["kind"] == "fixed-curvature":
            np.testing.assert_allclose(sizes, method["curvature"] * (reach / REACH) ** 2, rtol=1e-9)
        else:
            np.testing.assert_allclose(reach, REACH / math.sqrt(method["width"]), rtol=1e-12)
        drawn += 1
    assert drawn >= 3
    assert ax.get_ylim()[1] >= max(max(r for r in m["reach"] if r is not None) for m in methods.values()
                                   if m["kind"] in ("fixed-width", "fixed-curvature") and
                                   m["label"] in doc["headline"].values())

    # fronts: every sweep point of each family, the front through the JSON's front labels
    for front in doc["fronts"]:
        ax = figures[f"front_{front['y']}_vs_{front['x']}"].axes[0]
        offsets = {c.get_label(): np.asarray(c.get_offsets()) for c in ax.collections}
        lines = _lines(ax)
        xs = []
        for family, words in (("fixed-width", "fixed width"), ("fixed-curvature", "fixed curvature")):
            points = sorted((m[front["x"]], m[front["y"]]) for m in doc["methods"] if m["kind"] == family)
            xs += [p[0] for p in points]
            np.testing.assert_allclose(sorted(map(tuple, offsets[f"{words} sweep"].tolist())), points, rtol=1e-12)
            on = sorted((methods[label][front["x"]], methods[label][front["y"]]) for label in front["front"][family])
            line = lines[f"{words} front"]
            np.testing.assert_allclose(np.column_stack([line.get_xdata(), line.get_ydata()]), np.reshape(on, (-1, 2)),
                                       rtol=1e-12)
        spans_decade = max(x for x in xs if x > 0) / min(x for x in xs if x > 0) >= 10
        assert ax.get_xscale() == ("log" if spans_decade else "linear")
        assert ax.get_xlabel().endswith(")") and ax.get_ylabel().endswith("(rad)")


# ----------------------------------------------------------------------------- study


def test_study_figure_has_each_conditions_success_and_time_with_its_interval(monkeypatch, capsys, tmp_path):
    kept = _spy(monkeypatch, "study_figures")
    folder = tmp_path / "figs"
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(monkeypatch, capsys, "study", "--users", "2", "--attempts", "1", "--json",
                             "--figures", folder, "--out", tmp_path / "s.rrd")
    assert code == 0, err
    doc = json.loads(out)
    figures = kept[0]
    _check_files(folder, figures)
    fig = figures["success_and_time"]
    _check_readable(fig)
    success_ax, time_ax = fig.axes[:2]
    conditions = list(doc["kernels"]["fixed-width"]["conditions"])
    for ax, key, scale in ((success_ax, "success", 100.0), (time_ax, "time_s", 1.0)):
        assert [t.get_text().replace("\n", " ") for t in ax.get_xticklabels()] == conditions
        for kernel, k in doc["kernels"].items():
            container = next(c for c in ax.containers if c.get_label() == kernel.replace("-", " "))
            data_line, _caps, (segments,) = container.lines
            expected = [(i, k["conditions"][c][key]) for i, c in enumerate(conditions)
                        if k["conditions"][c][key]["mean"] is not None]
            assert [round(x) for x in data_line.get_xdata()] == [i for i, _ in expected]
            np.testing.assert_allclose(data_line.get_ydata(), [scale * e["mean"] for _, e in expected])
            for seg, (_, e) in zip(segments.get_segments(), expected):
                if None in e["ci95"]:  # one success: a mean without an interval, drawn as a bare point
                    assert seg[0][1] == pytest.approx(seg[1][1]) == pytest.approx(scale * e["mean"])
                    continue
                assert [seg[0][1], seg[1][1]] == pytest.approx([scale * v for v in e["ci95"]])
    assert "(%" in success_ax.get_ylabel() and "(s)" in time_ax.get_ylabel()
    lows = [e["time_s"]["ci95"][0] for k in doc["kernels"].values() for e in k["conditions"].values()
            if e["time_s"]["ci95"][0] is not None]
    if lows:  # (a study where no condition has two successes has no time interval at all)
        assert time_ax.get_ylim()[0] <= min(lows)  # an interval below 0 s is drawn whole, not cut


# ----------------------------------------------------------------------------- sweep

GRID = "methods:\n  prior: {}\n  fixed-width: {widths: [0.5, 32]}\n  fixed-curvature: {curvatures: [2]}\n"


def test_sweep_box_plot_has_each_methods_median_quartiles_and_session_count(monkeypatch, capsys, tmp_path):
    kept = _spy(monkeypatch, "sweep_figures")
    (tmp_path / "grid.yaml").write_text(GRID)
    folder = tmp_path / "figs"
    code, out, err = run_cli(monkeypatch, capsys, "sweep", SAMPLES / "herb_unnatural.mcap",
                             SAMPLES / "iiwa14_unnatural.mcap", "--grid", tmp_path / "grid.yaml", "--workers", "1",
                             "--out", tmp_path / "t.parquet", "--json", "--figures", folder)
    assert code == 0, err
    doc = json.loads(out)
    figures = kept[0]
    _check_files(folder, figures)
    fig = figures["error_per_method"]
    _check_readable(fig)
    ax = fig.axes[0]
    metric = doc["summary"]["error_metric"]
    methods = doc["summary"]["methods"]
    ticks = [t.get_text() for t in ax.get_yticklabels()]
    assert len(ticks) == len(methods)
    medians = {line.get_gid(): line for line in ax.get_lines() if (line.get_gid() or "").startswith("median:")}
    boxes = {p.get_gid(): p for p in ax.patches}
    assert len(boxes) == len(methods) == len(medians)
    for tick, m in zip(ticks, methods):
        stats = m["metrics"][metric]
        median, box = medians[f"median:{m['method']}"], boxes[f"box:{m['method']}"]
        assert f"n={m['sessions']}" in tick
        assert median.get_xdata()[0] == pytest.approx(stats["median"])
        x = box.get_path().vertices[:, 0]
        assert (x.min(), x.max()) == pytest.approx((stats["q25"], stats["q75"]))
    values = [v for m in methods for v in (m["metrics"][metric]["q25"], m["metrics"][metric]["q75"])]
    if max(values) / min(v for v in values if v > 0) >= 10:
        assert ax.get_xscale() == "log"
    assert ax.get_xlabel() == f"{metric.replace('_', ' ')} (rad)"


def test_figures_into_a_file_is_a_one_line_error_before_any_work(monkeypatch, capsys, tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("not a folder")
    code, out, err = run_cli(monkeypatch, capsys, "compare-kernels", SAMPLES / "herb_unnatural.mcap",
                             "--out", tmp_path / "c.rrd", "--figures", taken)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [f"error: --figures {taken}: exists and is not a folder"]
    assert not (tmp_path / "c.rrd").exists() and taken.read_text() == "not a folder"


def test_a_sweep_with_only_error_rows_still_writes_its_figure(tmp_path):
    rows = [{"session": "a.mcap", "method": None, "error": "a.mcap: not a session log"}]
    summary = {"error_metric": "loo_error", "methods": []}
    written = viz_figures.write_sweep_figures(tmp_path, rows, summary)
    assert sorted(p.name for p in written) == ["error_per_method.png", "error_per_method.svg"]
    _check_files(tmp_path, ["error_per_method"])
