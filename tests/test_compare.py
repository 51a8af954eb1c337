"""compare-kernels: the paper's claims on constructed examples with known answers, and end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from retarget_cli.compare import (
    FRONT_PLANES,
    REACH_FACTOR,
    ComparisonInput,
    LearnerSettings,
    MethodSpec,
    TABLE_COLUMNS,
    compare_methods,
    default_methods,
    examples_needed,
    far_grid,
    metrics_json,
    peak_acceleration,
    mean_error,
    table_rows,
    train_method,
)

N_JOINTS = 7
JOINTS = tuple(f"/j{i}" for i in range(1, 8))
REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_logs" / "herb_unnatural.mcap"


class ZeroPrior:
    """f_prior = 0: the offset is the whole function, so targets are offsets."""

    joint_names = JOINTS

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.zeros((np.atleast_2d(X).shape[0], N_JOINTS))


def _needed(spec: MethodSpec, x: np.ndarray, targets: np.ndarray, X: np.ndarray, intended: np.ndarray,
            tolerance: float) -> float:
    method = train_method(spec, x, targets, LearnerSettings())
    k = examples_needed(method, X, np.zeros_like(intended), intended, tolerance)
    return np.inf if k is None else k


def _global_offset_case(seed: int = 0, count: int = 30):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.75, 0.75, (count, 4))
    targets = np.zeros((count, N_JOINTS))
    targets[:, 1] = 0.6  # the unnatural prior's constant on J2, to be taken out everywhere
    X = rng.uniform(-0.75, 0.75, (1500, 4))
    intended = np.zeros((1500, N_JOINTS))
    intended[:, 1] = 0.6
    return x, targets, X, intended


def _wide_enough_width(x, targets, X, intended, tolerance, needed_by_curvature) -> float:
    """The narrowest fixed width (largest w) that recovers the offset as fast as fixed curvature."""
    for width in (25.0, 16.0, 9.0, 4.0, 2.0, 1.0, 0.5, 0.25):
        if _needed(MethodSpec("fixed-width", width=width), x, targets, X, intended, tolerance) <= needed_by_curvature:
            return width
    raise AssertionError("no fixed width recovers the global offset")


def test_global_offset_needs_fewer_examples_with_varying_widths_and_wide_fixed_width_disturbs_far() -> None:
    x, targets, X, intended = _global_offset_case()
    tolerance = 0.25 * 0.6
    by_curvature = _needed(MethodSpec("fixed-curvature", curvature=1.0), x, targets, X, intended, tolerance)
    by_narrow = _needed(MethodSpec("fixed-width", width=25.0), x, targets, X, intended, tolerance)
    assert np.isfinite(by_curvature)
    assert by_curvature < by_narrow

    # A fixed width wide enough to match it spreads a small local correction over far regions.
    width = _wide_enough_width(x, targets, X, intended, tolerance, by_curvature)
    assert width < 25.0
    x0 = np.zeros(4)
    local_x = x0 + np.array([[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0]])
    local_targets = np.zeros((3, N_JOINTS))
    local_targets[:, 3] = 0.12  # a small fix of the elbow near x0 only
    rng = np.random.default_rng(1)
    far = rng.uniform(-1.5, 1.5, (4000, 4))
    far = far[np.linalg.norm(far - x0, axis=1) > 1.2]
    change = {}
    for spec in (MethodSpec("fixed-curvature", curvature=1.0), MethodSpec("fixed-width", width=width)):
        offset = train_method(spec, local_x, local_targets, LearnerSettings()).final.predict(far)
        change[spec.kind] = mean_error(offset, np.zeros_like(offset))
    assert change["fixed-width"] > 3.0 * change["fixed-curvature"]


def _problem(x, targets, frames_x, intended=None, limits=None) -> ComparisonInput:
    F = frames_x.shape[0]
    return ComparisonInput(
        joint_names=JOINTS, prior=ZeroPrior(), example_x=x, example_targets=targets,
        example_indices=np.arange(x.shape[0]), frames_x=frames_x,
        times_ns=np.arange(F, dtype=np.int64) * 33_333_333,
        limits=limits if limits is not None else np.tile([-3.0, 3.0], (N_JOINTS, 1)),
        intended=intended,
    )


def test_curvature_bound_holds_for_sparse_examples_and_report_shows_excess_for_close_ones() -> None:
    c = 2.0
    frames = np.zeros((5, 4))
    # Sparse: corrections of 0.5 rad give sigma = 0.5; 8 sigma apart along the first angle.
    sparse_x = np.array([[0.0, 0, 0, 0], [4.0, 0, 0, 0], [8.0, 0, 0, 0]])
    targets = np.zeros((3, N_JOINTS))
    targets[:, 0] = [0.5, -0.5, 0.5]
    specs = [MethodSpec("fixed-curvature", curvature=c)]
    sparse = compare_methods(_problem(sparse_x, targets, frames), specs).metrics[0]
    assert sparse.max_curvature <= c * (1 + 1e-6)
    assert sparse.max_curvature == pytest.approx(c, rel=1e-3)
    # Close, same sign (0.2 rad apart, sigma 0.5): the terms' curvatures add up to almost 2c.
    close_x = np.array([[0.0, 0, 0, 0], [0.2, 0, 0, 0]])
    close_targets = np.zeros((2, N_JOINTS))
    close_targets[:, 0] = [0.5, 0.8]
    result = compare_methods(_problem(close_x, close_targets, frames), specs)
    assert result.metrics[0].max_curvature > 1.5 * c
    row = dict(zip(TABLE_COLUMNS, table_rows(result)[0]))
    assert row["bound"] == c and row["max_curvature"] > 1.5 * row["bound"]


def test_reach_is_sigma_times_sqrt_2ln10_and_global_offset_reaches_everywhere() -> None:
    x = np.array([[0.0, 0, 0, 0], [6.0, 0, 0, 0]])
    targets = np.zeros((2, N_JOINTS))
    targets[:, 1] = [0.8, 0.2]
    result = compare_methods(_problem(x, targets, np.zeros((4, 4))), [
        MethodSpec("fixed-width", width=4.0), MethodSpec("fixed-curvature", curvature=2.0),
        MethodSpec("global-offset")])
    fixed, curved, glob = result.metrics
    assert fixed.reach == pytest.approx([0.5 * REACH_FACTOR] * 2)
    # larger corrections propagate further: sigma_i = sqrt(|a_i| / c)
    expected = [np.sqrt(0.8 / 2.0) * REACH_FACTOR, np.sqrt(0.2 / 2.0) * REACH_FACTOR]
    assert curved.reach == pytest.approx(expected, rel=1e-6)
    assert glob.reach == (np.inf, np.inf)
    # the kernel really is at 10% at that distance
    learner = result.methods[0].learner
    at_reach = learner.predict(np.array([[fixed.reach[0], 0, 0, 0]]))[0, 1]
    assert at_reach / 0.8 == pytest.approx(0.1, rel=1e-3)


def test_loo_error_global_offset_and_batch_ridge() -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (6, 4))
    targets = np.zeros((6, N_JOINTS))
    targets[:, 1] = 0.6
    result = compare_methods(_problem(x, targets, x.copy()), default_methods([4.0], [2.0], 4.0))
    by_kind = {m.kind: m for m in result.metrics}
    assert by_kind["global-offset"].loo_error == pytest.approx(0.0, abs=1e-12)  # a constant is exact
    assert by_kind["prior"].loo_error == pytest.approx(0.6)
    assert 0 < by_kind["batch-ridge"].loo_error < 0.6
    # batch ridge interpolates its examples
    batch = next(m for m in result.methods if m.spec.kind == "batch-ridge")
    assert np.allclose(batch.final.predict(x), targets, atol=1e-6)


def test_unnamed_joints_are_left_alone() -> None:
    x = np.array([[0.0, 0, 0, 0], [0.2, 0, 0, 0]])
    targets = np.full((2, N_JOINTS), np.nan)
    targets[0, 1] = 0.5
    targets[1, 3] = 0.3  # the second example names only J4: J2 keeps what the first put there
    for kind, extra in (("fixed-width", {"width": 4.0}), ("fixed-curvature", {"curvature": 2.0})):
        method = train_method(MethodSpec(kind, **extra), x, targets, LearnerSettings())
        after = method.final.predict(x)
        assert after[0, 1] == pytest.approx(0.5, abs=0.05 if kind == "fixed-width" else 0.1)
        assert after[1, 3] == pytest.approx(0.3, abs=1e-9)
        assert np.allclose(after[:, [0, 2, 4, 5, 6]], 0.0)
    # The global offset averages each joint over the examples that name it (an unnamed joint is no 0).
    constant = train_method(MethodSpec("global-offset"), x, targets, LearnerSettings()).final.predict(x[:1])[0]
    np.testing.assert_allclose(constant, [0, 0.5, 0, 0.3, 0, 0, 0])


def test_peak_acceleration_of_a_known_parabola_skips_gaps() -> None:
    t = np.arange(100, dtype=np.int64) * 10_000_000  # 100 Hz
    s = t * 1e-9
    Q = np.stack([0.5 * 3.0 * s ** 2] + [np.zeros_like(s)] * 6, axis=1)  # q'' = 3 rad/s^2
    assert peak_acceleration(Q, t) == pytest.approx(3.0, rel=1e-6)
    Q[50] = np.nan
    Q[60] = Q[60] + 10.0  # not a gap: a real jump is seen
    assert peak_acceleration(Q, t) > 1e4
    Q[60] = np.nan
    assert peak_acceleration(Q, t) == pytest.approx(3.0, rel=1e-6)


def test_far_grid_points_are_visited_frames_far_from_examples() -> None:
    rng = np.random.default_rng(4)
    frames = rng.uniform(-1, 1, (3000, 4))
    frames[::50] = np.nan
    examples = frames[[1, 2, 3]]
    far = far_grid(frames, examples, steps=5, far_distance=0.8)
    assert far.size > 20
    assert np.isfinite(frames[far]).all()
    distance = np.linalg.norm(frames[far][:, None] - examples[None], axis=2).min(axis=1)
    assert (distance > 0.8).all()
    assert np.unique(far).size == far.size


def _far_grid_by_definition(frames: np.ndarray, steps: int) -> np.ndarray:
    """The docstring's definition, brute force: each grid point's nearest frame within half a step."""
    ok = np.flatnonzero(np.isfinite(frames).all(axis=1))
    lo, hi = np.percentile(frames[ok], [2.0, 98.0], axis=0)
    half = np.maximum((hi - lo) / max(steps - 1, 1) / 2.0, 1e-9)
    grid = np.stack(np.meshgrid(*[np.linspace(a, b, steps) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 4)
    norm = np.max(np.abs(grid[:, None, :] - frames[ok][None]) / half, axis=2)
    nearest = np.argmin(norm, axis=1)
    return ok[np.unique(nearest[norm[np.arange(len(grid)), nearest] <= 1.0])]


def test_far_grid_snaps_like_its_definition_and_stays_small_on_long_sessions() -> None:
    import tracemalloc

    rng = np.random.default_rng(5)
    frames = np.cumsum(rng.normal(0.0, 0.03, (1500, 4)), axis=0)
    frames[::17] = np.nan
    frames[200:300] = frames[100:200]  # repeated poses: ties go to the earliest frame
    frames[:, 2] = np.where(np.isfinite(frames[:, 2]), 0.4, np.nan)  # a constant angle (held twist)
    for steps in (1, 4, 7):
        assert np.array_equal(far_grid(frames, frames[:0], steps), _far_grid_by_definition(frames, steps))
    # A long session (20k frames): no (grid x frames) distance matrix (that was over 1 GB).
    long = np.cumsum(rng.normal(0.0, 0.01, (20_000, 4)), axis=0)
    tracemalloc.start()
    far_grid(long, long[::2000])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64e6


def test_repeated_widths_and_curvatures_are_one_method_each() -> None:
    labels = [m.label for m in default_methods([4.0, 4, 16.0], [2.0, 2.0], 4.0)]
    assert labels == ["prior", "fixed-width w=4", "fixed-width w=16", "fixed-curvature c=2", "global-offset",
                      "batch-ridge w=4"]


def test_json_payload_matches_table_rows() -> None:
    rng = np.random.default_rng(5)
    x = rng.uniform(-0.5, 0.5, (5, 4))
    targets = np.zeros((5, N_JOINTS))
    targets[:, 1] = 0.6 + rng.normal(0, 0.02, 5)
    frames = rng.uniform(-0.7, 0.7, (400, 4))
    intended = np.zeros((400, N_JOINTS))
    intended[:, 1] = 0.6
    result = compare_methods(_problem(x, targets, frames, intended), default_methods([4.0, 16.0], [2.0], 4.0))
    payload = json.loads(json.dumps(metrics_json(result)))
    for row, method in zip(table_rows(result), payload["methods"]):
        cells = dict(zip(TABLE_COLUMNS, row))
        assert cells["method"] == method["label"]
        for key in ("loo_error", "visited_error", "far_error", "far_change", "max_curvature",
                    "peak_acceleration", "peak_offset_acceleration", "clamped_frames"):
            expected = method[key]
            assert (np.isnan(cells[key]) and expected is None) or cells[key] == pytest.approx(expected), key


# ----------------------------------------------------------------------------- end to end


def write_up_session(path: Path, seconds: float = 30.0, n_examples: int = 8, seed: int = 0,
                     example_errors: dict[int, dict[int, float]] | None = None) -> None:
    """A small simulated session repairing HERB's unnatural prior: intended = NP, examples = NP(x) + 0.01.

    ``example_errors``: {example: {joint: added rad}} to build bad examples on purpose.
    """
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.writer import write_session
    from retarget_cli.priors import LinearPrior
    from retarget_cli.session import SKELETON_JOINTS, Examples, Session
    from retarget_cli.skeleton import operator_skeleton

    config = load_robot_config("herb_unnatural")
    rng = np.random.default_rng(seed)
    frames = int(seconds * 30)
    t = np.arange(frames) / 30.0
    X = np.stack([np.pi + 0.5 * np.sin(2 * np.pi * t / 17 + 0.3), 0.75 + 0.35 * np.sin(2 * np.pi * t / 11 + 1.0),
                  0.4 * np.sin(2 * np.pi * t / 13), 1.1 + 0.4 * np.sin(2 * np.pi * t / 7 + 2.0)], axis=1)
    positions = operator_skeleton(X, "right", config.base_rotation, config.angle_offsets)
    positions = positions + rng.normal(0.0, 0.002, positions.shape)
    intended = LinearPrior.from_config(config, "natural").predict(X)
    index = np.linspace(frames * 0.05, frames * 0.95, n_examples).round().astype(np.int64)
    targets = intended[index] + rng.normal(0.0, 0.01, (n_examples, N_JOINTS))
    for example, errors in (example_errors or {}).items():
        for joint, value in errors.items():
            targets[example, joint] += value
    times = np.arange(frames, dtype=np.int64) * 33_333_333 + 1_000_000_000
    write_session(path, Session(
        source=str(path), times_ns=times, joint_names=SKELETON_JOINTS, positions=positions,
        examples=Examples(times[index], index, config.arm_joints, targets),
        intended=intended, intended_joint_names=config.arm_joints, robot="herb_unnatural",
    ))


def _rrd_entities(path: Path) -> set[str]:
    import rerun as rr

    return {str(chunk.entity_path) for chunk in rr.chunk.RrdReader(str(path)).stream()}


def _strips(path: Path, entity: str, timeline: str) -> tuple[np.ndarray, np.ndarray]:
    """The (rows, points, 2) line strips logged on ``entity`` and their ``timeline`` values."""
    import rerun as rr

    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) == entity and "LineStrips2D:strips" in batch.schema.names:
            rows = [np.array(cell.as_py()[0]) for cell in batch.column("LineStrips2D:strips")]
            return np.stack(rows), batch.column(timeline).to_numpy()
    raise AssertionError(f"{entity} has no strips")


def _row_transform(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """The per-row (translation, scale) ``(R, 3)`` logged on ``entity``."""
    import rerun as rr

    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) == entity and "Transform3D:scale" in batch.schema.names:
            return tuple(np.array([cell.as_py()[0] for cell in batch.column(f"Transform3D:{name}")])
                         for name in ("translation", "scale"))
    raise AssertionError(f"{entity} has no transform")


def _table(stdout: str) -> dict[str, list[str]]:
    """The rich table's body rows by their first cell."""
    rows = [line.split("│")[1:-1] for line in stdout.splitlines() if line.count("│") > 5]
    table: dict[str, list[str]] = {}
    for cells in rows:  # the first table (headline rows) wins over the sweep table below it
        table.setdefault(cells[0].strip(), [c.strip() for c in cells])
    return table


def test_compare_kernels_end_to_end_writes_rrd_and_json(tmp_path: Path) -> None:
    """On the bundled sample (no SESSION argument) when it exists, else on a simulated UP session;
    ``--json`` is a flag: one JSON document on stdout, no file (``--json -`` once wrote a file named -)."""
    args = []
    if not SAMPLE.is_file():
        write_up_session(tmp_path / "up.mcap")
        args = [str(tmp_path / "up.mcap")]
    out = tmp_path / "compare.rrd"
    env = dict(os.environ, COLUMNS="400", NO_COLOR="1", TERM="dumb")
    proc = subprocess.run(
        [sys.executable, "-m", "retarget_cli.cli", "compare-kernels", *args, "--out", str(out), "--json",
         "--resamples", "20"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)  # the whole of stdout is one JSON document
    assert sorted(p.name for p in tmp_path.iterdir()) == ["compare.rrd"]
    assert "wrote" in proc.stderr and payload["summary"] in " ".join(proc.stderr.split())
    assert "┏" not in proc.stderr  # with --json no table is printed, in any command (console.print_table)
    # the tables (the same run without --json) carry the JSON's numbers
    proc = subprocess.run(
        [sys.executable, "-m", "retarget_cli.cli", "compare-kernels", *args, "--out", str(tmp_path / "c2.rrd")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    table = _table(proc.stdout)
    for label in payload["headline"].values():
        method = next(m for m in payload["methods"] if m["label"] == label)
        cells = dict(zip(TABLE_COLUMNS, table[label]))
        for key in ("loo_error", "visited_error", "far_error", "max_curvature", "peak_acceleration", "clamped_frames"):
            value = method[key]
            text = "-" if value is None else (f"{value:.4g}" if isinstance(value, float) else str(value))
            assert cells[key] == text, (label, key)
    labels = [m["label"] for m in payload["methods"]]
    widths = [m["width"] for m in payload["methods"] if m["kind"] == "fixed-width" and not m["role"]]
    curvatures = [m["curvature"] for m in payload["methods"] if m["kind"] == "fixed-curvature"]
    assert len(widths) >= 8 and len(curvatures) >= 8 and 4.0 in widths and 2.0 in curvatures
    assert {m["role"] for m in payload["methods"]} >= {"matched-curvature", "matched-acceleration", "first-kernel"}
    assert payload["session"]["sha256"] and payload["tool"].startswith("retarget ")
    by_label = {m["label"]: m for m in payload["methods"]}
    matched = by_label[payload["headline"]["matched-curvature"]]
    reference = by_label[payload["headline"]["fixed-curvature"]]
    assert matched["max_curvature"] == pytest.approx(reference["max_curvature"], rel=0.02)
    assert len(payload["fronts"]) == 4 and payload["summary"]
    # the matched curve: every curvature of the sweep against both rivals, each with its interval
    curve = payload["matched_curve"]
    assert curve["resamples"] == 20 and sorted({p["curvature"] for p in curve["points"]}) == sorted(curvatures)
    for point in curve["points"]:
        if point["width"] is not None:
            assert point["difference"] == pytest.approx(point["error_curvature"] - point["error_width"])
    assert {e["family"] + e["end"] for e in payload["grid_extension"]["ends"]} == {
        "fixed-widthlow", "fixed-widthhigh", "fixed-curvaturelow", "fixed-curvaturehigh"}
    # training repairs the unnatural prior where the operator moved
    assert reference["visited_error"] < 0.5 * by_label["prior"]["visited_error"]
    # the recording reads back and holds every headline method's slices, ghosts and joint series
    entities = _rrd_entities(out)
    for label in payload["headline"].values():
        slug = MethodSpec("prior").slug if label == "prior" else next(
            m for m in default_slugs(payload) if m[0] == label)[1]
        assert any(e.startswith("/ghosts/" + slug + "/") for e in entities), slug
        assert any(e.startswith("/joints/") and e.endswith("/" + slug) for e in entities), slug
        if label != "prior":
            assert any(e.startswith("/slices/") and e.endswith("/" + slug) for e in entities), slug
            assert any(e.startswith("/arriving/") and e.endswith("/" + slug) for e in entities), slug
    assert any(e.startswith("/width_vs_correction/fixed-curvature_c2") for e in entities)
    # the example-index timeline: just after example k the function passes through it (eta = 1),
    # drawn with y flipped for the 2D view
    strips, steps = _strips(out, "/arriving/j2/shoulder_pitch/fixed-curvature_c2", "examples_given")
    x = np.array(payload["examples"]["x"])
    targets = np.array(payload["examples"]["targets"], dtype=float)
    assert steps.tolist() == list(range(1, len(x) + 1))
    middle = strips[:, strips.shape[1] // 2]
    assert np.allclose(middle[:, 0], x[:, 1], atol=1e-5)
    assert np.allclose(middle[:, 1], -targets[:, 1], atol=1e-5)
    # the same rows sit on the example-number timeline the recording opens on (else the tab is empty)
    _, on_slice_timeline = _strips(out, "/arriving/j2/shoulder_pitch/fixed-curvature_c2", "slice_through_example")
    assert on_slice_timeline.tolist() == payload["examples"]["indices"]
    # ... and each row is stretched onto the same plot box by its own transform (a 0.02 rad
    # correction must not draw as a flat line): every curve point lands inside the box
    translation, scale = _row_transform(out, "/arriving/j2/shoulder_pitch")
    drawn = strips * scale[:, None, :2] + translation[:, None, :2]
    assert np.all(drawn[..., 0] >= -1e-6) and np.all(drawn[..., 0] <= 1 + 1e-6)
    assert np.all(drawn[..., 1] <= 1e-6) and np.all(drawn[..., 1] >= -0.5 - 1e-6)
    assert np.ptp(drawn[..., 1], axis=1).min() > 0.1  # every row fills a good part of the box height
    # every tab has rows on the session's time (the timeline it opens on), as seconds from the start
    columns = _columns(out)
    joint_time = columns[("/joints/j1/fixed-curvature_c2", "session_time")]
    assert joint_time.min() == 0 and joint_time.dtype.kind in "mi"
    slice_time = columns[("/slices/j2/shoulder_pitch/fixed-curvature_c2", "session_time")]
    assert slice_time.size == len(x) and np.all(np.diff(slice_time.astype(np.int64)) > 0)
    # series are named by the method's label, as the tables and the other tabs name them
    assert columns[("/joints/j1/fixed-curvature_c2", "SeriesLines:names")][0] == ["fixed-curvature c=2"]
    # the fronts tab: each family's points (every swept method) and its front, on every plane
    for key in (f"{y}_vs_{x}" for y, x in FRONT_PLANES):
        for family in ("fixed-width", "fixed-curvature"):
            labels = columns[(f"/fronts/{key}/{family}/points", "Points2D:labels")][0]
            assert sorted(labels) == sorted(m["label"] for m in payload["methods"] if m["kind"] == family)
            plane = next(d for d in payload["fronts"] if f"{d['y']}_vs_{d['x']}" == key)
            strip = np.array(columns[(f"/fronts/{key}/{family}/front", "LineStrips2D:strips")][0][0])
            assert len(strip) == 2 * len(plane["front"][family])  # a staircase: two corners per front point


def _columns(path: Path) -> dict[tuple[str, str], object]:
    """(entity, column) -> the column of the recording (time columns as numpy, others as lists)."""
    import rerun as rr

    out: dict[tuple[str, str], object] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            column = batch.column(name)
            value = column.to_numpy() if name == "session_time" else column.to_pylist()
            out.setdefault((str(chunk.entity_path), name), value)
    return out


def default_slugs(payload: dict) -> list[tuple[str, str]]:
    """(label, slug) of every method of a compare-kernels JSON, rebuilt from its fields."""
    return [(m["label"], MethodSpec(m["kind"], width=m["width"], curvature=m["curvature"], role=m["role"]).slug)
            for m in payload["methods"]]


@pytest.mark.parametrize("args, message", [
    (["missing.mcap", "--out", "c.rrd"], "missing.mcap: no such session log"),
    (["--out", "c.rrd", "--widths", "4,abc"], "--widths '4,abc'"),
    (["--out", "c.rrd", "--curvatures=-1"], "--curvatures: every value must be a finite number > 0"),
    (["--out", "c.rrd", "--curvature=-1"], "--curvatures: every value must be a finite number > 0"),  # old spelling
    (["--out", "no/such/folder/c.rrd"], "--out no/such/folder/c.rrd: cannot write there"),
    (["--out", "c.rrd", "--resamples", "5"], "--resamples must be 10 or more, got 5"),
])
def test_compare_kernels_bad_options_give_one_line_errors_and_no_output(tmp_path: Path, args, message) -> None:
    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.run([sys.executable, "-m", "retarget_cli.cli", "compare-kernels", *args], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_compare_kernels_takes_session_config_prior_and_settings_from_model_yaml(tmp_path: Path, monkeypatch) -> None:
    from typer.testing import CliRunner

    from retarget_cli.cli import app

    session = tmp_path / "up.mcap"
    write_up_session(session, seconds=12.0, n_examples=4)
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    trained = runner.invoke(app, ["train", str(session), "--curvature", "1.5", "--prior", "unnatural"])
    assert trained.exit_code == 0, trained.output
    result = runner.invoke(app, ["compare-kernels", "--out", "c.rrd", "--json", "--widths", "4", "--curvature", "1",
                                 "--resamples", "20"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    assert Path(payload["session"]["path"]).resolve() == session.resolve()  # the model's session, not the sample
    assert payload["prior"] == "unnatural"
    assert payload["headline"]["fixed-curvature"] == "fixed-curvature c=1.5"  # the model's curvature, the reference
    assert [m["label"] for m in payload["methods"] if m["kind"] == "fixed-curvature"] == [
        "fixed-curvature c=1", "fixed-curvature c=1.5"]


# ----------------------------------------------------------------------------- the fair fight: sweeps, rivals, fronts


def _sparse_problem(seed: int = 7, count: int = 6, steps: int = 600) -> ComparisonInput:
    """Examples of different correction sizes (0.1-0.6 rad) on a 30 Hz trajectory through them."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, (count, 4))
    targets = np.zeros((count, N_JOINTS))
    targets[:, 1] = rng.uniform(0.1, 0.6, count) * rng.choice([-1.0, 1.0], count)
    targets[:, 3] = rng.uniform(-0.1, 0.1, count)
    t = np.linspace(0.0, 1.0, steps)[:, None]
    frames = np.concatenate([x[i] + (x[(i + 1) % count] - x[i]) * t for i in range(count)])
    intended = np.zeros((frames.shape[0], N_JOINTS))
    intended[:, 1] = 0.3
    return _problem(x, targets, frames, intended)


def test_default_grids_are_log_spaced_and_span_the_sessions_correction_sizes() -> None:
    from retarget_cli.compare import correction_sizes_of, sweep_grids

    problem = _sparse_problem()
    sizes = correction_sizes_of(problem)
    by_hand = np.linalg.norm(problem.example_targets, axis=1)  # zero prior: the targets are the corrections
    np.testing.assert_allclose(sizes, by_hand)
    w, c = 4.0, 2.0
    grid = sweep_grids(sizes, w, c)
    widths, curvatures = np.array(grid.widths), np.array(grid.curvatures)
    assert widths.size >= 8 and curvatures.size >= 8
    for values in (widths, curvatures):  # log grids: one constant ratio
        ratios = values[1:] / values[:-1]
        assert np.allclose(ratios, ratios[0]) and ratios[0] > 1
    assert w in grid.widths and c in grid.curvatures
    # every width fixed curvature c gives one of these corrections (c/|a|) lies inside the width sweep,
    # with the margin on both sides ...
    assert widths.min() * 8 <= c / by_hand.max() and c / by_hand.min() <= widths.max() / 8 * 1.0000001
    # ... and every per-term curvature w|a| a swept width gives them lies inside the curvature sweep
    per_term = widths[:, None] * by_hand[None, :]
    assert curvatures.min() <= per_term.min() and per_term.max() <= curvatures.max()
    # explicit grids are taken as given (sorted, repeats once)
    assert sweep_grids(sizes, w, c, widths=[16, 1, 1]).widths == (1.0, 16.0)


def test_matched_width_reproduces_fixed_curvatures_achieved_curvature_within_2_percent() -> None:
    from retarget_cli.learner import FixedCurvature, FixedWidth, OffsetLearner, max_curvature
    from retarget_cli.compare import matched_rivals

    problem = _sparse_problem()
    c = 2.0
    rivals = matched_rivals(problem, c)

    def trained(policy) -> OffsetLearner:  # independently of compare.py's training
        learner = OffsetLearner(policy)
        for xi, yi in zip(problem.example_x, problem.example_targets):
            learner.update(xi, yi)
        return learner

    reference = max_curvature(trained(FixedCurvature(c)))
    matched = max_curvature(trained(FixedWidth(rivals.matched_curvature.width)))
    assert matched == pytest.approx(reference, rel=0.02)
    assert rivals.reference_curvature == pytest.approx(reference, rel=1e-9)
    # the first-kernel width is c/|a_1| with a_1 the first example's whole correction (eta = 1)
    assert rivals.first_kernel == pytest.approx(c / np.linalg.norm(problem.example_targets[0]), rel=1e-3)
    # matched peak offset acceleration, measured by hand with second differences at 30 Hz
    dt = 1.0 / 30.0

    def peak_offset_acceleration(learner: OffsetLearner) -> float:
        o = learner.predict(problem.frames_x)
        return float(np.abs((o[2:] - 2 * o[1:-1] + o[:-2]) / dt ** 2).max())

    assert peak_offset_acceleration(trained(FixedWidth(rivals.matched_acceleration.width))) == pytest.approx(
        peak_offset_acceleration(trained(FixedCurvature(c))), rel=0.02)


def _dominated_by_definition(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Brute force: i is dominated when some j is no worse in both and better in one."""
    n = x.size
    out = np.zeros(n, dtype=bool)
    for i in range(n):
        for j in range(n):
            if x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i]):
                out[i] = True
    return out


def test_pareto_front_is_exactly_the_non_dominated_points() -> None:
    from retarget_cli.compare import pareto_front

    rng = np.random.default_rng(11)
    for trial in range(40):
        n = int(rng.integers(1, 30))
        x = rng.integers(0, 8, n).astype(float)  # small integers: ties and repeats
        y = rng.integers(0, 8, n).astype(float)
        if trial % 5 == 0:
            y[0] = np.nan  # unmeasured: never on the front, dominates nothing
        on = pareto_front(x, y)
        finite = np.isfinite(y)
        expected = np.zeros(n, dtype=bool)
        expected[finite] = ~_dominated_by_definition(x[finite], y[finite])
        assert np.array_equal(on, expected), (x, y)


def test_fronts_of_a_session_are_non_dominated_and_the_summary_names_the_measured_winner() -> None:
    from retarget_cli.compare import compare_session, dominance, headline_labels

    problem = _sparse_problem()
    result = compare_session(problem, 4.0, 2.0, widths=[0.5, 2.0, 8.0, 32.0], curvatures=[0.5, 2.0, 8.0], resamples=20)
    assert [m.label for m in result.metrics if m.role] == [
        spec.label for spec in result.rivals.specs()]
    assert headline_labels(result)[:3] == ["prior", "fixed-curvature c=2",
                                          result.headline["matched-curvature"]]
    by_label = {m.label: m for m in result.metrics}
    for d in result.fronts:
        for family, labels in d.front.items():
            members = [m for m in result.metrics if m.kind == family]
            x = np.array([getattr(m, d.x) for m in members], dtype=float)
            y = np.array([getattr(m, d.y) for m in members], dtype=float)
            dominated = _dominated_by_definition(x, y)
            assert sorted(labels) == sorted(m.label for m, dom in zip(members, dominated) if not dom)
            xs = [getattr(by_label[label], d.x) for label in labels]
            assert xs == sorted(xs)
    # the winner on a plane is the family whose best error within each budget is lower: checked
    # here by brute force over the budgets 'dominance' uses
    d = next(d for d in result.fronts if (d.y, d.x) == ("visited_error", "max_curvature"))
    per_family = [[m.max_curvature for m in result.metrics if m.kind == f] for f in ("fixed-width", "fixed-curvature")]
    assert d.x_range == (max(min(v) for v in per_family), min(max(v) for v in per_family))  # budgets both sampled
    budgets = np.geomspace(*d.x_range, 65)

    def best(family: str, budget: float) -> float:
        return min((m.visited_error for m in result.metrics if m.kind == family and m.max_curvature <= budget),
                   default=np.inf)

    gap = np.array([best("fixed-curvature", b) - best("fixed-width", b) for b in budgets])
    winner = "fixed-width" if gap.mean() > 0 else "fixed-curvature"
    assert d.winner == winner
    assert d.advantage == pytest.approx(abs(gap.mean()), rel=1e-9)
    assert d.dominates == bool((gap * (1 if winner == "fixed-width" else -1) >= 0).all())
    # the fronts are descriptive: where a front's winner depends on where the grids end, the summary
    # does not claim it (its verdicts come from the matched curve's intervals)
    assert "dominates" not in result.summary
    # either family can win: swap which family has the lower errors and the verdict follows
    from dataclasses import replace

    swapped = [replace(m, kind={"fixed-width": "fixed-curvature", "fixed-curvature": "fixed-width"}.get(m.kind, m.kind))
               for m in result.metrics]
    assert dominance(swapped, "visited_error", "max_curvature").winner == (
        "fixed-curvature" if winner == "fixed-width" else "fixed-width")


def test_sweep_options_take_lists_and_log_grids_and_name_what_is_wrong() -> None:
    from retarget_cli.commands.compare import _numbers
    from retarget_cli.errors import RetargetError

    assert _numbers("1,4,16", "--widths") == (1.0, 4.0, 16.0)
    grid = _numbers("0.25:64:9", "--widths")  # 9 log-spaced values, ratio 2 here
    assert grid == (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
    for text, message in (("1:2", "LOW:HIGH:COUNT"), ("2:1:4", "0 < LOW <= HIGH"), ("0:1:3", "0 < LOW <= HIGH"),
                          ("1,x", "separated by commas"), ("1,-2", "finite number > 0")):
        with pytest.raises(RetargetError, match="--curvature") as info:
            _numbers(text, "--curvature")
        assert message in str(info.value)


# ----------------------------------------------------------------------------- filtered accelerations


def _savgol_9_2_by_hand(F: int) -> np.ndarray:
    """(F, F) the Savitzky-Golay smoother (window 9, order 2, edges by the window's own quadratic fit),
    built from the textbook interior weights (-21, 14, 39, 54, 59, 54, 39, 14, -21)/231 and a least-squares
    quadratic over the first and last 9 frames (no scipy)."""
    S = np.zeros((F, F))
    h = np.array([-21, 14, 39, 54, 59, 54, 39, 14, -21]) / 231.0
    for k in range(4, F - 4):
        S[k, k - 4:k + 5] = h
    V = np.vander(np.arange(9.0), 3)
    projection = V @ np.linalg.solve(V.T @ V, V.T)  # fitted values of the window's quadratic
    S[:4, :9] = projection[:4]
    S[F - 4:, F - 9:] = projection[5:]
    return S


class FirstAnglePrior:
    """q_j = x_0 for every joint: the commanded trajectory is the first arm angle itself."""

    joint_names = JOINTS

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.repeat(np.atleast_2d(X)[:, :1], N_JOINTS, axis=1)


def test_filtered_acceleration_of_a_noisy_quadratic_is_the_quadratics_within_the_derived_noise() -> None:
    """x_0(t) = a t^2 / 2 + v t plus white noise sigma at 30 Hz: the filter keeps a quadratic exactly,
    so the filtered second difference is a plus noise whose standard deviation per frame is
    sigma * |row of (second difference o smoother)| / dt^2 (the smoother built by hand). Peak and 99th
    percentile lie within 5 of the largest such deviations of a (a 5-sigma miss among 300 frames has
    probability < 2e-4); the raw peak is the tracker's noise (sigma sqrt(6) / dt^2 each frame), far off."""
    from retarget_cli.compare import peak_and_percentile, smoothed_angles

    F, dt, a, v, sigma = 300, 1.0 / 30.0, 10.0, 0.3, 0.002
    t = np.arange(F) * dt
    X = np.zeros((F, 4))
    X[:, 0] = 0.5 * a * t**2 + v * t + np.random.default_rng(1).normal(0.0, sigma, F)
    X[:, 1:] = 0.1  # still: no acceleration
    times = np.round(t * 1e9).astype(np.int64)
    D = np.zeros((F - 2, F))
    for k in range(F - 2):
        D[k, k:k + 3] = (1.0, -2.0, 1.0)
    deviation = sigma * np.linalg.norm(D @ _savgol_9_2_by_hand(F), axis=1).max() / dt**2
    assert deviation < 0.1 * a  # the derivation's point: the filtered noise is small against a
    peak, p99 = peak_and_percentile(smoothed_angles(X)[:, :1], times)
    assert abs(peak - a) <= 5 * deviation and abs(p99 - a) <= 5 * deviation
    raw_peak, _ = peak_and_percentile(X[:, :1], times)
    assert raw_peak > a + 2 * sigma * np.sqrt(6.0) / dt**2  # unfiltered: several noise deviations away
    # compare-kernels measures the commanded trajectory (the prior here) on the same filtered input
    problem = ComparisonInput(joint_names=JOINTS, prior=FirstAnglePrior(), example_x=np.zeros((0, 4)),
                              example_targets=np.zeros((0, N_JOINTS)), example_indices=np.zeros(0, int),
                              frames_x=X, times_ns=times, limits=np.tile([-1e4, 1e4], (N_JOINTS, 1)))
    prior = compare_methods(problem, [MethodSpec("prior")]).metrics[0]
    assert (prior.peak_acceleration_filtered, prior.p99_acceleration_filtered) == pytest.approx((peak, p99))
    assert prior.peak_acceleration == pytest.approx(raw_peak)


def test_runs_shorter_than_the_filter_window_are_left_out() -> None:
    from retarget_cli.compare import smoothed_angles

    X = np.arange(40.0)[:, None] * np.ones((1, 4))
    X[8] = np.nan  # frames 0-7: a run of 8 < 9, left out; 9-39: smoothed (a line stays a line)
    out = smoothed_angles(X)
    assert np.isnan(out[:9]).all()
    np.testing.assert_allclose(out[9:], X[9:], atol=1e-9)


def test_sensitivity_redraws_the_curve_under_each_setting_and_names_the_flips() -> None:
    """Each (eta, lambda) curve re-matches its widths under its own settings (their achieved curvature is
    fixed curvature's under those settings, within the 2 % contract) and the JSON's flips are exactly
    the curvatures where the verdicts differ, read off the curves' points."""
    from dataclasses import replace

    from retarget_cli.compare import compare_session, sensitivity_settings, fixed_width_metric, train_method, \
        achieved_curvature, offset_targets

    assert sensitivity_settings((0.5, 1.0), (0.0, 0.2, 2.0)) == ((0.5, 0.0), (0.5, 0.2), (0.5, 2.0), (1.0, 0.0),
                                                                  (1.0, 0.2))  # eta * lambda <= 1 only
    problem = _sparse_problem(steps=60)
    result = compare_session(problem, 4.0, 2.0, widths=[1.0, 4.0, 16.0], curvatures=[0.5, 2.0, 8.0], resamples=20,
                             sensitivity=((0.5, 0.0), (1.0, 0.2)))
    assert [(c.learning_rate, c.regularization) for c in result.sensitivity] == [(0.5, 0.0), (1.0, 0.2)]
    for curve in result.sensitivity:
        changed = replace(problem, settings=replace(problem.settings, learning_rate=curve.learning_rate,
                                                    regularization=curve.regularization))
        for point in curve.of("matched-curvature"):
            fc = train_method(MethodSpec("fixed-curvature", curvature=point.curvature), changed.example_x,
                              offset_targets(changed), changed.settings, snapshots=False)
            kappa = achieved_curvature(fc.learner)
            assert point.achieved_curvature == pytest.approx(kappa, rel=1e-9)
            assert fixed_width_metric(changed, point.width, "max_curvature") == pytest.approx(kappa, rel=0.02)
    flips = metrics_json(result)["sensitivity"]["flips"]
    curves = (result.curve, *result.sensitivity)
    for role, listed in flips.items():
        flipping = [c for c in (0.5, 2.0, 8.0) if len({curve.verdict_at(role, c) for curve in curves}) > 1]
        assert sorted({c for f in listed for c in (0.5, 2.0, 8.0) if f["low"] <= c <= f["high"]}) == flipping
