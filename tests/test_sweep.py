"""`retarget sweep`: the same table on the local default and on a real scheduler + worker (loopback),
a broken file is an error row, a resumed run reuses its cells, and the rows hold the metrics.

The corpus is tiny (two 30 s simulated sessions and one broken file) and the grid three methods, so
the whole module runs in seconds. The scheduler and the worker are ``dask scheduler`` / ``dask
worker`` processes started here on 127.0.0.1 and stopped by their process ids.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from retarget_cli.cli import main

from rrd_readback import read_back

GRID = """\
methods:
  prior: {}
  global-offset: {}
  fixed-curvature: {curvatures: [2]}
"""


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.writer import write_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.simulate import SimulationOptions, simulate_session

    folder = tmp_path_factory.mktemp("corpus")
    (folder / "day1").mkdir()
    for name, preset, scenario, seed in (("a.mcap", "herb_unnatural", "unnatural", 3),
                                         ("day1/b.mcap", "herb", "natural", 4)):
        config = load_robot_config(preset)
        session = simulate_session(config, joint_limits(config), scenario, seed, SimulationOptions(duration_s=30.0))
        write_session(folder / name, session, encoding="json", metadata=session.metadata)
    (folder / "day1" / "broken.mcap").write_bytes(b"\x89MCAP0\r\n" + b"not really" * 10)
    (folder / "notes.txt").write_text("not a session: the folder search skips it")
    (folder / "grid.yaml").write_text(GRID)
    return folder


def _scheduler_address(info: Path, deadline: float) -> str:
    """The address in dask's scheduler file, once it is whole: the scheduler creates the file before
    it writes it, so on a loaded machine it can be read empty (seen: JSONDecodeError at char 0)."""
    while time.monotonic() < deadline:
        try:
            return json.loads(info.read_text())["address"]
        except (FileNotFoundError, ValueError, KeyError):
            time.sleep(0.1)
    raise TimeoutError(f"dask scheduler wrote no address to {info} within 60 s")


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory):
    """A `dask scheduler` and one `dask worker` on the loopback address; yields the address."""
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    log = open(folder / "dask.log", "wb")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(info)],
                              stdout=log, stderr=log, env=env, cwd=folder)]
    try:
        address = _scheduler_address(info, deadline=time.monotonic() + 60)
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                      stdout=log, stderr=log, env=env, cwd=folder))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=5)  # a worker slow to close under load is killed, not waited for
            except subprocess.TimeoutExpired:
                proc.kill()
        log.close()


def _sweep(capsys, *args: str) -> dict:
    main(["sweep", *args, "--json"])
    return json.loads(capsys.readouterr().out)


def _rows(path: Path) -> list[dict]:
    return pq.read_table(path).to_pylist()


def test_local_and_remote_scheduler_give_identical_tables_and_resume(corpus, scheduler, tmp_path, capsys):
    grid = str(corpus / "grid.yaml")
    local = tmp_path / "local.parquet"
    first = _sweep(capsys, str(corpus), "--out", str(local), "--grid", grid, "--workers", "1")
    remote = tmp_path / "remote.parquet"
    second = _sweep(capsys, str(corpus), "--out", str(remote), "--grid", grid, "--scheduler", scheduler)
    # Each run extracted and evaluated everything itself (separate caches beside the outputs) ...
    for run in (first, second):
        assert run["counts"]["extracted"] == 2 and run["counts"]["extract_reused"] == 0
        assert run["counts"]["cells"] == 6 and run["counts"]["cells_reused"] == 0
    # ... and the engines agree to the byte (rows sorted, no time or host in the file).
    assert local.read_bytes() == remote.read_bytes()
    rows = _rows(local)
    assert len(rows) == 2 * 3 + 1
    assert [r["session"] for r in rows] == sorted(r["session"] for r in rows)

    # The broken file is one row holding its error; the others have none.
    broken = [r for r in rows if r["error"]]
    assert len(broken) == 1 and broken[0]["session"].endswith("broken.mcap")
    assert "broken.mcap" in broken[0]["error"] and broken[0]["method"] is None

    # A re-run with the same output and cache reuses every cell and writes the same bytes.
    before = remote.read_bytes()
    again = _sweep(capsys, str(corpus), "--out", str(remote), "--grid", grid, "--scheduler", scheduler)
    assert again["counts"]["cells_reused"] == 6 and again["counts"]["extract_reused"] == 2
    assert remote.read_bytes() == before
    # An interrupted run: one session's evaluated block lost; only its cells are evaluated again.
    blocks = sorted((remote.with_name(remote.name + ".cache") / "cells").glob("*/*.json"))
    assert len(blocks) == 2  # one block per session (30 s sessions: all three methods fit one block)
    blocks[0].unlink()
    resumed = _sweep(capsys, str(corpus), "--out", str(remote), "--grid", grid, "--scheduler", scheduler)
    assert resumed["counts"]["cells_reused"] == 3 and resumed["counts"]["extract_reused"] == 2
    assert remote.read_bytes() == before


def test_strict_makes_a_damaged_session_an_error_row_and_never_reuses_its_cells(corpus, scheduler, tmp_path, capsys):
    """--strict: a log with a zeroed chunk is one error row holding the damage (the corpus goes on),
    whether it is read now or a non-strict run left its cache entry and cells; without --strict the
    same cache gives it evaluated rows. The frames lost are counted here from the intact file."""
    from mcap.reader import make_reader
    from test_mcap_damage import _chunks, _skeleton_messages

    data = (corpus / "a.mcap").read_bytes()
    start, end, chunk = _chunks(data)[5]
    lost = _skeleton_messages(chunk)
    with open(corpus / "a.mcap", "rb") as handle:
        frames = make_reader(handle).get_summary().statistics.channel_message_counts[1]  # /skeleton
    damaged = tmp_path / "corpus" / "a_zeroed.mcap"
    damaged.parent.mkdir()
    damaged.write_bytes(data[:start] + bytes(end - start) + data[end:])
    out = tmp_path / "r.parquet"
    args = [str(damaged), str(corpus / "day1" / "b.mcap"), "--out", str(out), "--grid", str(corpus / "grid.yaml"),
            "--scheduler", scheduler]
    refusal = f"{damaged.resolve()}: damaged: 1 chunks, {lost} frames lost ("

    def damaged_rows() -> list[dict]:
        return [r for r in _rows(out) if r["session"] == str(damaged)]

    def refused() -> None:
        (row,) = damaged_rows()
        assert row["method"] is None and row["error"].startswith(refusal), row["error"]
        assert row["error"].endswith("; refused by --strict") and "\n" not in row["error"]

    first = _sweep(capsys, *args, "--strict")  # read now: refused, nothing of it cached as evaluated
    refused()
    assert (first["counts"]["cells"], first["counts"]["error_rows"]) == (3, 1)  # the intact session's cells only
    plain = _sweep(capsys, *args)  # without --strict: evaluated, one row per method, on the frames left
    rows = damaged_rows()
    assert len(rows) == 3 and not any(r["error"] for r in rows)
    assert {r["frames"] for r in rows} == {frames - lost}
    assert plain["counts"]["cells"] == 6 and plain["counts"]["cells_reused"] == 3
    again = _sweep(capsys, *args, "--strict")  # its entry and cells are in the cache now: refused all the same
    refused()
    assert again["counts"]["cells"] == 3 and again["counts"]["cells_reused"] == 3
    assert again["provenance"]["strict"] is True


def test_rows_hold_the_metrics_measured_independently(corpus, scheduler, tmp_path, capsys):
    """The prior's and the global offset's visited error, recomputed here from the log with numpy."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.skeleton import arm_angles

    out, rrd = tmp_path / "r.parquet", tmp_path / "corpus.rrd"
    _sweep(capsys, str(corpus / "a.mcap"), "--out", str(out), "--grid", str(corpus / "grid.yaml"),
           "--scheduler", scheduler, "--rrd", str(rrd))
    rows = {r["method"]: r for r in _rows(out)}
    recording = read_back(rrd)
    for family in ("prior", "global-offset", "fixed-curvature"):  # one session: one point per family
        labels = recording[f"/plane/{family}/points"]["Points2D:labels"][0].to_pylist()[0]
        assert labels == [f"a.mcap: {'fixed-curvature c=2' if family == 'fixed-curvature' else family}"]
    assert {"/distribution/prior", "/distribution/global-offset", "/distribution/fixed-curvature_c_2"} <= set(recording)
    config = load_robot_config("herb_unnatural")
    session = read_session(corpus / "a.mcap", config)
    X = arm_angles(session, config, joint_limits(config)).values
    spec = config.priors["unnatural"]  # the prior the log records (operator_prior)
    prior_q = X @ spec.matrix.T + spec.bias
    intended = session.intended  # joint order of the simulated stream = the config's arm joints
    assert session.intended_joint_names == tuple(config.arm_joints)

    def visited(Q: np.ndarray) -> float:
        ok = np.isfinite(Q).all(axis=1) & np.isfinite(intended).all(axis=1)
        return float(np.linalg.norm(Q[ok] - intended[ok], axis=1).mean())

    frames = session.examples.frame_index
    targets = session.examples.targets
    offset = np.mean(targets - (X[frames] @ spec.matrix.T + spec.bias), axis=0)
    assert rows["prior"]["visited_error"] == pytest.approx(visited(prior_q), rel=1e-9)
    assert rows["global-offset"]["visited_error"] == pytest.approx(visited(prior_q + offset), rel=1e-9)
    assert rows["prior"]["prior"] == "unnatural" and rows["prior"]["robot"] == "herb_unnatural"
    assert rows["fixed-curvature c=2"]["curvature"] == 2.0 and rows["fixed-curvature c=2"]["examples"] == len(frames)
    assert rows["fixed-curvature c=2"]["visited_error"] < rows["prior"]["visited_error"]
    # The learned method's number, by an independent NORMA written here (CONVENTIONS section 1): residual,
    # decay, append a = eta*r with one width per example w = c/||a||_2 (the config's kernel mode is
    # "vector"; a settings slip that reads it as per-joint moves this number), widths capped at max_width,
    # then f = prior + o clamped to the limits on the visited frames.
    kernel = config.kernel
    assert kernel.per_joint == "vector"
    eta, lam, cap = kernel.learning_rate, kernel.regularization, kernel.max_width
    order = np.argsort(session.examples.times_ns, kind="stable")
    centres, coefficients, widths = [], [], []

    def offset(x: np.ndarray) -> np.ndarray:
        if not centres:
            return np.zeros((x.shape[0], targets.shape[1]))
        d2 = ((x[:, None, :] - np.array(centres)[None]) ** 2).sum(axis=2)
        return np.exp(-0.5 * d2 * np.array(widths)[None]) @ np.array(coefficients)

    for k in order:
        x = X[frames[k]][None]
        residual = targets[k] - (x @ spec.matrix.T + spec.bias)[0] - offset(x)[0]
        coefficients = [(1.0 - eta * lam) * a for a in coefficients]
        a = eta * residual
        centres.append(x[0])
        coefficients.append(a)
        widths.append(min(2.0 / np.linalg.norm(a), cap))
    limits = joint_limits(config)
    learned = np.clip(prior_q + offset(np.where(np.isfinite(X), X, 0.0)), limits[:, 0], limits[:, 1])
    learned[~np.isfinite(X).all(axis=1)] = np.nan
    assert rows["fixed-curvature c=2"]["visited_error"] == pytest.approx(visited(learned), rel=1e-6)


def test_bad_corpus_and_grid_are_one_line_errors(corpus, tmp_path, capsys):
    out = str(tmp_path / "r.parquet")
    for args, needle in (
        ([str(tmp_path / "missing")], "no such file, folder or pattern"),
        ([str(tmp_path / "*.nothing")], "matches no file"),
        ([str(corpus), "--grid", str(corpus / "notes.txt")], "unknown key"),
        ([str(corpus), "--grid", str(tmp_path / "grid.yml")], f"error: --grid {tmp_path / 'grid.yml'}: no such grid file"),
        ([str(corpus), "--scheduler", "nonsense"], "--scheduler nonsense: cannot connect (missing port number"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(["sweep", *args, "--out", out])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and needle in err and "\n" not in err
    bad = tmp_path / "grid.yaml"
    bad.write_text("methods:\n  fixed-widht: {widths: [1]}\n")
    with pytest.raises(SystemExit):
        main(["sweep", str(corpus), "--out", out, "--grid", str(bad)])
    err = capsys.readouterr().err
    assert "methods.fixed-widht is not a method kind; valid: prior, fixed-width" in err
    assert not Path(out).exists()


def test_make_sample_operators_is_a_deterministic_corpus_of_distinct_operators(tmp_path, capsys):
    """N operators x (UP repair, NP adaptation); traits from the study's operator model: the example
    error measured in each log (targets - intended pose at the example frames) follows the RMS of the
    operator's proprioceptive bias, recomputed here from ``study.draw_operators``."""
    from retarget_cli.logs.reader import read_session
    from retarget_cli.study import StudyParameters, draw_operators

    for out in ("a", "b"):
        main(["make-sample", str(tmp_path / out), "--operators", "3", "--duration", "40", "--config", "herb",
              "--seed", "7", "--json"])
        listing = json.loads(capsys.readouterr().out)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.mcap"))
    assert [str(f) for f in files] == [f"op{i:02d}/herb_{s}.mcap" for i in range(3) for s in ("natural", "unnatural")]
    assert len(listing["files"]) == 6
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    bias = [float(np.sqrt(np.mean(op.bias ** 2))) for op in draw_operators(3, 7, StudyParameters())]
    for i in range(3):
        up = read_session(tmp_path / "a" / f"op{i:02d}" / "herb_unnatural.mcap")
        np_ = read_session(tmp_path / "a" / f"op{i:02d}" / "herb_natural.mcap")
        assert up.metadata["operator"] == np_.metadata["operator"] == f"op{i:02d}"
        assert (up.metadata["operator_prior"], np_.metadata["operator_prior"]) == ("unnatural", "natural")
        error = up.examples.targets - up.intended[up.examples.frame_index]
        assert 0.6 * bias[i] < float(np.sqrt(np.mean(error ** 2))) < 1.5 * bias[i]


def test_pareto_front_keeps_the_settings_nothing_beats():
    from retarget_cli.viz_sweep import pareto_front

    # (curvature, error): (2, 0.3) is beaten by (1, 0.2); (4, 0.1) and (1, 0.2) and (0, 0.5) are not.
    points = np.array([[2.0, 0.3], [4.0, 0.1], [1.0, 0.2], [0.0, 0.5], [5.0, 0.1]])
    assert pareto_front(points).tolist() == [[0.0, 0.5], [1.0, 0.2], [4.0, 0.1]]


def test_summary_by_hand():
    """Quartiles, wins at matched curvature and the paired counts on rows whose answers are worked out here."""
    from retarget_cli.sweep import summarize

    def row(session, kind, err, curv, width=None, c=None):
        label = {"prior": "prior", "fixed-width": f"fixed-width w={width:g}" if width else "",
                 "fixed-curvature": f"fixed-curvature c={c:g}" if c else ""}[kind]
        return {"session": session, "robot": "herb", "prior": "unnatural", "method": label, "kind": kind,
                "width": width, "curvature": c, "role": "", "visited_error": err, "max_curvature": curv}

    rows = []
    for s, (ec, e4) in {"a": (0.1, 0.2), "b": (0.3, 0.2), "c": (0.15, 0.25)}.items():
        rows += [row(s, "prior", 0.5, 0.0), row(s, "fixed-width", 0.4, 1.0, width=1.0),
                 row(s, "fixed-width", e4, 4.0, width=4.0), row(s, "fixed-curvature", ec, 3.5, c=2.0)]
    rows.append({"session": "broken", "error": "broken: not an MCAP file"})
    summary = summarize(rows)
    assert summary["error_metric"] == "visited_error" and summary["error_rows"] == 1
    fc = next(m for m in summary["methods"] if m["method"] == "fixed-curvature c=2")
    # sorted 0.1, 0.15, 0.3: median 0.15; linear quartiles halfway between neighbours: 0.125 and 0.225
    assert fc["metrics"]["visited_error"] == pytest.approx({"median": 0.15, "q25": 0.125, "q75": 0.225, "n": 3})
    # w=4 (curvature 4.0) is nearer 3.5 in ratio than w=1: the rival in every session; fixed curvature
    # is lower in a and c, higher in b.
    (match,) = summary["matched_curvature"]
    assert (match["wins"], match["losses"], match["ties"]) == (2, 1, 0)
    assert match["rivals"] == {"fixed-width w=4": 3}
    paired = next(t for t in summary["paired_tests"] if t["reference"] == "matched fixed-width")
    assert paired["median_difference"] == pytest.approx(-0.1)
    assert (paired["method_better"], paired["reference_better"]) == (2, 1)
    assert paired["sign_test_p"] == pytest.approx(1.0)  # 2 of 3 is no evidence either way


def test_two_sweeps_on_one_client_do_not_share_task_results(corpus, scheduler, tmp_path):
    """Task keys are unique per run: a second sweep on the same client (a notebook, a shared cluster)
    gets its own extract results (here: everything reused from the cache), not the first run's."""
    from distributed import Client

    from retarget_cli.sweep import find_sessions, load_grid, run_sweep

    sessions = find_sessions([str(corpus / "a.mcap")])
    grid = load_grid(corpus / "grid.yaml")
    with Client(scheduler, timeout="30s") as client:
        first = run_sweep(client, sessions, grid, tmp_path / "cache")
        second = run_sweep(client, sessions, grid, tmp_path / "cache")
    assert (first.cells, first.cells_reused, first.extract_reused) == (3, 0, 0)
    assert (second.cells, second.cells_reused, second.extract_reused) == (3, 3, 1)
    assert second.rows == first.rows


def test_folders_are_searched_for_every_suffix_the_reader_reads(tmp_path):
    from retarget_cli.logs.reader import SESSION_SUFFIXES
    from retarget_cli.sweep import find_sessions

    names = ["a.mcap", "x/b.bag", "x/y/c.db3", "x/D.BVH", "x/notes.txt", "x/y/model.yaml"]
    for name in names:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"")
    expected = sorted(str(tmp_path / n) for n in names if Path(n).suffix.lower() in SESSION_SUFFIXES)
    assert len(expected) == 4  # .mcap, .bag, .db3, .bvh (any case); not the notes or the model
    assert [str(p) for p in find_sessions([str(tmp_path)])] == expected
    # a glob and a file naming the same session: found once
    assert [str(p) for p in find_sessions([str(tmp_path / "*.mcap"), str(tmp_path / "a.mcap")])] == expected[:1]


def test_the_cache_key_changes_with_the_code_not_only_the_version_number():
    # The version number stays 0.1.0 while the code changes: the key carries a fingerprint of the
    # package's sources (computed here independently), so older code's cache is not reused.
    import hashlib

    import retarget_cli
    from retarget_cli import __version__, sweep

    root = Path(retarget_cli.__file__).resolve().parent
    digest = hashlib.sha256()
    for source in sorted(root.rglob("*.py")):
        digest.update(source.relative_to(root).as_posix().encode() + b"\0" + source.read_bytes())
    key = sweep.cache_key("a" * 64, "b" * 64)
    assert key == f"{'a' * 64}_{'b' * 16}_{__version__}+{digest.hexdigest()[:12]}"
    assert sweep.cache_key("a" * 64, "b" * 64, version="older") != key


# ----------------------------------------------------------------------------- the stages, in-process
# The stage functions a Dask worker runs (extract_task, evaluate_task) called directly on one short
# simulated session, so their results are checked here rather than only through a worker process.


@pytest.fixture(scope="module")
def short_session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An 8 s simulated herb_unnatural session (unnatural scenario, seed 3) whose metadata names its operator."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.writer import write_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.simulate import SimulationOptions, simulate_session

    path = tmp_path_factory.mktemp("short") / "s.mcap"
    config = load_robot_config("herb_unnatural")
    session = simulate_session(config, joint_limits(config), "unnatural", 3, SimulationOptions(duration_s=8.0))
    write_session(path, session, encoding="json", metadata={**session.metadata, "operator": "op07"})
    return path


def test_extract_caches_the_arrays_the_reader_gives_and_a_rerun_finds_them_by_the_logs_robot(short_session, tmp_path):
    """The cache entry (read back with numpy, not load_cached) holds the session as logs.reader and
    skeleton read it; with no --config the second extract finds the entry through the robot the log
    names (the robots/<sha>.txt hint) without reading the log again."""
    import hashlib

    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.skeleton import arm_angles
    from retarget_cli.sweep import extract_task, load_cached

    cache = tmp_path / "cache"
    first = extract_task(str(short_session), None, str(cache), defaults=False)
    assert "error" not in first, first.get("error")
    sha = hashlib.sha256(short_session.read_bytes()).hexdigest()
    assert first["reused"] is False and first["sha256"] == sha and first["done"] == {}
    assert (cache / "robots" / f"{sha}.txt").read_text() == "herb_unnatural"  # the config the log's metadata names
    assert (first["user"], first["config"], first["prior"]) == ("op07", "herb_unnatural", "unnatural")

    config = load_robot_config("herb_unnatural")
    session = read_session(short_session, config)
    X = arm_angles(session, config, joint_limits(config)).values
    frames = session.examples.frame_index
    with np.load(first["cache"], allow_pickle=False) as data:
        stored = {k: data[k] for k in data.files}
    meta = json.loads(str(stored.pop("meta")))
    assert meta["user"] == "op07" and meta["frames"] == session.frame_count == len(X)
    assert np.array_equal(stored["times_ns"], session.times_ns)
    assert np.array_equal(stored["angles"], X, equal_nan=True)
    assert np.array_equal(stored["intended"], session.intended, equal_nan=True)
    assert np.array_equal(stored["limits"], joint_limits(config))
    assert stored["joint_names"].tolist() == list(config.arm_joints)
    assert stored["prior_names"].tolist() == list(config.priors)
    for i, name in enumerate(config.priors):
        assert np.array_equal(stored["prior_matrices"][i], config.priors[name].matrix)
        assert np.array_equal(stored["prior_biases"][i], config.priors[name].bias)
    usable = np.isfinite(X[frames]).all(axis=1)  # every simulated example names every arm joint
    assert meta["examples"] == int(usable.sum()) > 0
    assert np.array_equal(stored["example_x"], X[frames][usable])
    assert np.array_equal(stored["example_targets"], session.examples.targets[usable])
    loaded_meta, loaded = load_cached(first["cache"])
    assert loaded_meta == meta and sorted(loaded) == sorted(stored)

    again = extract_task(str(short_session), None, str(cache), defaults=False)
    assert again["reused"] is True and again["cache"] == first["cache"] and again["user"] == "op07"


def test_evaluate_task_measures_each_method_by_hand_and_a_failing_method_is_its_own_row(short_session, tmp_path):
    """A block whose middle method cannot be trained (width inf): that cell is a row holding the
    learner's message, the others are measured (visited error of the prior and of the global offset
    recomputed here with numpy) and only they are stored; the next extract finds them done, past a
    damaged block file."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.logs.reader import read_session
    from retarget_cli.robot import joint_limits
    from retarget_cli.skeleton import arm_angles
    from retarget_cli.sweep import MethodSetting, evaluate_task, extract_task, learner_settings

    cache = tmp_path / "cache"
    outcome = extract_task(str(short_session), "herb_unnatural", str(cache), defaults=False)
    methods = [MethodSetting("prior"), MethodSetting("fixed-width", width=math.inf), MethodSetting("global-offset")]
    settings = learner_settings(outcome["kernel"], {})
    rows = evaluate_task(outcome["cache"], "unnatural", methods, settings, ["c0", "c1", "c2"], str(cache))

    config = load_robot_config("herb_unnatural")
    session = read_session(short_session, config)
    X = arm_angles(session, config, joint_limits(config)).values
    spec = config.priors["unnatural"]
    prior_q = X @ spec.matrix.T + spec.bias
    frames = session.examples.frame_index
    offset = np.mean(session.examples.targets - prior_q[frames], axis=0)

    def visited(Q: np.ndarray) -> float:
        ok = np.isfinite(Q).all(axis=1) & np.isfinite(session.intended).all(axis=1)
        return float(np.linalg.norm(Q[ok] - session.intended[ok], axis=1).mean())

    assert list(rows) == ["c0", "c1", "c2"]
    assert [rows[c]["method"] for c in rows] == ["prior", "fixed-width w=inf", "global-offset"]
    assert rows["c1"]["error"] == "FixedWidth: width must be a finite number > 0 (got inf)"
    assert "visited_error" not in rows["c1"]
    assert rows["c0"]["error"] is None and rows["c2"]["error"] is None
    assert rows["c0"]["visited_error"] == pytest.approx(visited(prior_q), rel=1e-9)
    assert rows["c2"]["visited_error"] == pytest.approx(visited(prior_q + offset), rel=1e-9)
    for cell in rows.values():
        assert (cell["user"], cell["robot"], cell["prior"], cell["frames"]) == ("op07", "herb_unnatural", "unnatural", len(X))

    (block,) = (cache / "cells" / outcome["key"]).glob("*.json")
    assert json.loads(block.read_text()) == {"c0": rows["c0"], "c2": rows["c2"]}  # the failed cell is not stored
    (block.parent / "0-damaged.json").write_text('{"c1": ')  # an interrupted write: evaluated again
    again = extract_task(str(short_session), "herb_unnatural", str(cache), defaults=False)
    assert "error" not in again, again.get("error")
    assert again["reused"] is True and again["done"] == {"c0": rows["c0"], "c2": rows["c2"]}


def test_a_failed_write_of_a_cache_entry_leaves_nothing_and_keeps_the_old_entry(tmp_path):
    """_write_npz writes beside the target and renames: metadata that cannot be written raises its
    own error, leaves no partial file and keeps the entry already there byte for byte."""
    from retarget_cli.sweep import _write_npz

    target = tmp_path / "entry.npz"
    _write_npz(target, {"x": np.arange(3.0)}, {"key": "old"})
    before = target.read_bytes()
    with pytest.raises(TypeError, match="Object of type set is not JSON serializable"):
        _write_npz(target, {"x": np.zeros(3)}, {"key": {"not", "json"}})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["entry.npz"]
    assert target.read_bytes() == before


def test_an_error_row_names_the_session_as_the_corpus_named_it():
    """The driver's error row: the session as the corpus named it, else the path the task got."""
    from retarget_cli.sweep import _error_row

    cases = (
        ({"session": "day1/b.mcap", "path": "/abs/day1/b.mcap", "sha256": "ab", "config": "herb", "error": "e1"},
         "unnatural", {"session": "day1/b.mcap", "sha256": "ab", "robot": "herb", "prior": "unnatural", "error": "e1"}),
        ({"path": "/abs/day1/b.mcap", "error": "e2"}, None,
         {"session": "/abs/day1/b.mcap", "sha256": None, "robot": None, "prior": None, "error": "e2"}),
        ({"session": "", "path": "/abs/c.mcap", "error": "e3"}, None,
         {"session": "/abs/c.mcap", "sha256": None, "robot": None, "prior": None, "error": "e3"}),
    )
    for outcome, prior, expected in cases:
        assert _error_row(outcome, prior) == expected


def test_a_double_star_pattern_searches_every_depth(tmp_path):
    from retarget_cli.sweep import find_sessions

    for name in ("a.mcap", "x/b.mcap", "x/y/c.mcap", "x/y/notes.txt"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"")
    expected = [str(tmp_path / n) for n in ("a.mcap", "x/b.mcap", "x/y/c.mcap")]  # ** matches zero or more folders
    assert [str(p) for p in find_sessions([str(tmp_path / "**" / "*.mcap")])] == expected
    assert [str(p) for p in find_sessions([str(tmp_path / "*" / "*.mcap")])] == expected[1:2]


def test_a_grid_file_gives_its_methods_configs_priors_and_settings(tmp_path):
    """load_grid keeps every key of the file (repeated names once, in order) and describe() gives
    them back as the provenance records them."""
    from retarget_cli.sweep import Grid, MethodSetting, load_grid

    path = tmp_path / "grid.yaml"
    path.write_text("methods:\n  fixed-width: {widths: [4, 1, 4]}\n  prior: {}\n"
                    "configs: [herb, iiwa14]\npriors: [unnatural, natural, unnatural]\n"
                    "settings: {learning_rate: 0.5, per_joint: true}\n")
    grid = load_grid(path)
    assert grid == Grid((MethodSetting("fixed-width", width=4.0), MethodSetting("fixed-width", width=1.0),
                         MethodSetting("prior")), ("herb", "iiwa14"), ("unnatural", "natural"),
                        {"learning_rate": 0.5, "per_joint": True})
    assert grid.describe() == {
        "methods": [{"kind": "fixed-width", "width": 4.0, "curvature": None, "role": ""},
                    {"kind": "fixed-width", "width": 1.0, "curvature": None, "role": ""},
                    {"kind": "prior", "width": None, "curvature": None, "role": ""}],
        "configs": ["herb", "iiwa14"], "priors": ["unnatural", "natural"],
        "settings": {"learning_rate": 0.5, "per_joint": True}}
    assert Grid().describe() == {"methods": None, "configs": None, "priors": None, "settings": {}}


def test_rows_sort_by_session_robot_prior_kind_role_width_curvature_then_error():
    """The table's order, worked out here: kinds in compare-kernels' order, rivals after sweep points
    of their kind, widths and curvatures ascending (no width first), error rows by message."""
    from retarget_cli.sweep import sort_key

    def r(name, session="a", robot="herb", prior="natural", kind="fixed-width", width=None, curvature=None,
          role="", error=None):
        return {"name": name, "session": session, "robot": robot, "prior": prior, "kind": kind, "width": width,
                "curvature": curvature, "role": role, "error": error}

    expected = [
        r("error a", kind=None, error="a: broken"), r("error b", kind=None, error="a: late"),
        r("prior", kind="prior"),
        r("w=0.5", width=0.5), r("w=2", width=2.0), r("w=16", width=16.0),
        r("rival w=1", width=1.0, role="matched-curvature"), r("rival w=8", width=8.0, role="matched-curvature"),
        r("c=0.5", kind="fixed-curvature", curvature=0.5), r("c=4", kind="fixed-curvature", curvature=4.0),
        r("offset", kind="global-offset"),
        r("ridge w=1", kind="batch-ridge", width=1.0), r("ridge w=3", kind="batch-ridge", width=3.0),
        r("prior unnatural", kind="prior", prior="unnatural"),
        r("iiwa", kind="prior", robot="iiwa14"),
        r("session b", kind="prior", session="b"),
    ]
    shuffled = [expected[i] for i in np.random.default_rng(5).permutation(len(expected))]
    assert [x["name"] for x in sorted(shuffled, key=sort_key)] == [x["name"] for x in expected]


def test_the_summary_lists_methods_in_kind_order_whichever_cell_they_first_appear_in():
    """Methods in compare-kernels' order (kind, then width) even when a later kind's first row comes
    from an earlier session, robot or prior (default methods differ per session)."""
    from retarget_cli.sweep import summarize

    def r(cell, kind, width=None):
        label = f"{kind} w={width:g}" if width else kind
        return {**cell, "method": label, "kind": kind, "width": width, "curvature": None, "role": "",
                "visited_error": 0.1}

    base = {"session": "s", "robot": "herb", "prior": "natural"}
    for field in ("session", "robot", "prior"):
        early, late = {**base, field: "a"}, {**base, field: "b"}
        rows = [r(early, "fixed-width", 4.0), r(early, "batch-ridge", 1.0), r(late, "fixed-width", 2.0),
                r(late, "prior")]
        order = [m["method"] for m in summarize(rows)["methods"]]
        assert order == ["prior", "fixed-width w=2", "fixed-width w=4", "batch-ridge w=1"], field


def test_extract_gives_compare_kernels_default_methods_and_caches_them_beside_the_entry(short_session, tmp_path):
    """Without a grid's methods, each session gets compare-kernels' default set at its config's width
    w and curvature c (the prior, widths and curvatures through w and c, the matched rivals, the
    global offset, batch ridge at w), written beside the cache entry and read from there next time."""
    from retarget_cli.config import load_robot_config
    from retarget_cli.sweep import extract_task

    cache = tmp_path / "cache"
    outcome = extract_task(str(short_session), None, str(cache))
    assert "error" not in outcome, outcome.get("error")
    kernel = load_robot_config("herb_unnatural").kernel
    methods = outcome["methods"]["unnatural"]  # the prior the log records
    by_kind: dict[str, list[dict]] = {}
    for method in methods:
        by_kind.setdefault(method["kind"], []).append(method)
    assert sorted(by_kind) == ["batch-ridge", "fixed-curvature", "fixed-width", "global-offset", "prior"]
    assert len(by_kind["prior"]) == len(by_kind["global-offset"]) == 1
    assert [m["width"] for m in by_kind["batch-ridge"]] == [kernel.width]
    assert kernel.width in [m["width"] for m in by_kind["fixed-width"] if not m["role"]]
    assert kernel.curvature in [m["curvature"] for m in by_kind["fixed-curvature"] if not m["role"]]
    assert {m["role"] for m in methods if m["role"]}, "the matched rivals of c are in the default set"
    (stored,) = Path(outcome["cache"]).parent.glob(f"{outcome['key']}.methods-*.json")
    assert json.loads(stored.read_text()) == methods
    marker = [{"kind": "prior", "width": None, "curvature": None, "role": ""}]
    stored.write_text(json.dumps(marker))
    again = extract_task(str(short_session), None, str(cache))  # the file is what a re-run uses
    assert again["reused"] is True and again["methods"] == {"unnatural": marker}


def test_a_grids_configs_each_evaluate_the_session_into_a_new_cache_folder(corpus, scheduler, tmp_path):
    """A grid naming robot configs evaluates every session under each of them (rows name the config,
    not the robot the log records), and run_sweep makes its cache folder, parents included."""
    from distributed import Client

    from retarget_cli.sweep import find_sessions, load_grid, run_sweep

    grid_file = tmp_path / "grid.yaml"
    grid_file.write_text("methods:\n  prior: {}\nconfigs: [herb, herb_unnatural]\n")
    cache = tmp_path / "runs" / "today" / "cache"
    with Client(scheduler, timeout="30s") as client:
        result = run_sweep(client, find_sessions([str(corpus / "a.mcap")]), load_grid(grid_file), cache)
    assert cache.is_dir() and result.errors == 0
    assert sorted((r["robot"], r["method"]) for r in result.rows) == [("herb", "prior"), ("herb_unnatural", "prior")]


def test_the_local_cluster_gives_workers_one_blas_thread_and_keeps_their_logs_off_the_terminal(capfd):
    """--workers N: each worker process runs with one BLAS/OpenMP thread (two workers on two cores
    must not start four threads each), even under a dask config that drops distributed's own default
    of the same (``distributed.nanny.pre-spawn-environ``), and the engine's INFO lines never reach
    the user's stderr."""
    import dask
    from distributed import Client

    from retarget_cli.sweep import local_cluster

    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    with dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
        cluster = local_cluster(1)
    try:
        with Client(cluster) as client:
            environments = list(client.run(lambda: {k: os.environ.get(k) for k in names}).values())
            assert client.submit(sum, [1, 2, 3]).result() == 6
    finally:
        cluster.close()
    assert environments == [dict.fromkeys(names, "1")]
    err = capfd.readouterr().err
    assert "distributed." not in err, err[:500]


def test_the_corpus_matched_curve_by_hand():
    """Per curvature the paired differences over sessions of fixed curvature c and the width matched to
    it there: mean, a session-bootstrap interval recomputed here from the same seeded draws, the sign
    test (scipy binomtest) and the verdict; and the bands of c."""
    from scipy.stats import binomtest

    from retarget_cli.sweep import SESSION_RESAMPLES, SESSION_SEED, summarize

    def fc(session, c, err):
        return {"session": session, "robot": "herb", "prior": "unnatural", "method": f"fixed-curvature c={c:g}",
                "kind": "fixed-curvature", "width": None, "curvature": c, "role": "", "visited_error": err,
                "max_curvature": 2 * c}

    def rival(session, c, width, err):
        return {"session": session, "robot": "herb", "prior": "unnatural", "kind": "fixed-width", "width": width,
                "method": f"fixed-width w={width:g} (matched curvature to c={c:g})", "curvature": c,
                "role": "matched-curvature", "visited_error": err, "max_curvature": 2 * c}

    # c = 1: fixed curvature lower by 0.02-0.04 in all 5 sessions; c = 4: +-0.01 alternating (no difference)
    lows = {"a": 0.02, "b": 0.03, "c": 0.04, "d": 0.02, "e": 0.03}
    rows = []
    for i, (s, gap) in enumerate(lows.items()):
        rows += [fc(s, 1.0, 0.2), rival(s, 1.0, 1.5 + i, 0.2 + gap)]
        rows += [fc(s, 4.0, 0.3), rival(s, 4.0, 6.0 + i, 0.3 + (0.01 if i % 2 else -0.01))]
    curve = summarize(rows)["matched_curve"]
    points = {p["curvature"]: p for p in curve["points"] if p["role"] == "matched-curvature"}
    for c, d in ((1.0, -np.array(list(lows.values()))), (4.0, np.array([0.01, -0.01, 0.01, -0.01, 0.01]))):
        p = points[c]
        assert p["sessions"] == 5 and p["difference"] == pytest.approx(d.mean())
        draws = np.random.default_rng(SESSION_SEED).integers(0, 5, (SESSION_RESAMPLES, 5))
        assert (p["low"], p["high"]) == pytest.approx(tuple(np.percentile(d[draws].mean(axis=1), [2.5, 97.5])))
        below, above = int((d < 0).sum()), int((d > 0).sum())
        assert (p["fixed_curvature_lower"], p["fixed_width_lower"]) == (below, above)
        assert p["sign_test_p"] == pytest.approx(binomtest(below, below + above, 0.5).pvalue)
    assert points[1.0]["verdict"] == "fixed curvature lower" and points[4.0]["verdict"] == "no difference shown"
    assert [(b["low"], b["high"], b["verdict"]) for b in curve["bands"]["matched-curvature"]] == [
        (1.0, 1.0, "fixed curvature lower"), (4.0, 4.0, "no difference shown")]
    assert curve["bands"]["matched-acceleration"] == []
