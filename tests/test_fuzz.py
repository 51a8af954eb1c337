"""Fuzzing in the suite (issue 11): property tests of the parsers and the learner's inputs, and a
seeded mutation corpus (MCAP, ``.bag``, ``.db3``, BVH, model, config, URDF) run through
``retarget_cli.cli.main`` in-process.

The corpus run takes the first ``RETARGET_FUZZ_MUTANTS`` mutants of their seeded order (default
112, eight cycles of ``fuzz_corpus.ORDER``, about 17 s), so every run (any machine, any load, one or
two pytest workers) tries the same inputs, and each kind in proportion. Every run must end in exit 0,
or exit 2 with one ``error:`` line; anything else (a traceback, another exit code, a stderr line of
1,000 characters or more, a Python warning, a silent loss, a partial file left behind: see
``fuzz_corpus.failure_of``) fails with the mutant named. The long run with the real executable, a memory limit and
a timeout is ``benchmarks/fuzz.py``.
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from retarget_cli import cli
from retarget_cli.errors import RetargetError
from retarget_cli.learner import FixedCurvature, FixedWidth, LearnerParameterError, OffsetLearner
from retarget_cli.logs import decoders
from retarget_cli.safe_yaml import MODEL_LIMITS, parse_yaml

from fuzz_corpus import build_base, failure_of, mutants, partial_files

# Mutants generated (seeded), 26 cycles of fuzz_corpus.ORDER: 104 MCAP, 26 .bag, 26 .db3, 52 BVH, 52 model,
# 52 config, 26 URDF, 26 examples files. Sized so that the whole corpus takes no longer than the 320 mutants
# of MCAP, model, config and URDF did before bags and BVH joined (about 0.13 s a mutant against 0.15 s).
CORPUS_SIZE = 364
IN_SUITE = int(os.environ.get("RETARGET_FUZZ_MUTANTS", "112"))
PROPERTY = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ----------------------------------------------------------------------------- property tests


_plain = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5),
    max_leaves=30,
)


@settings(PROPERTY, max_examples=50)
@given(_plain)
def test_safe_yaml_reads_what_yaml_writes(value):
    text = yaml.safe_dump(value, allow_unicode=True)
    assert parse_yaml(text.encode(), "x.yaml", "file", MODEL_LIMITS) == yaml.safe_load(text)


@PROPERTY
@given(st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_safe_yaml_on_any_bytes_returns_or_raises_one_line(data):
    try:
        parse_yaml(data, "x.yaml", "file", MODEL_LIMITS)
    except RetargetError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("x.yaml: ")


_json_like = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.sampled_from(
        ["transforms", "child_frame_id", "translation", "x", "y", "z", "joints", "name", "position", "confidence",
         "transform", "header"]), children, max_size=4),
    max_leaves=25,
)


@PROPERTY
@given(_json_like)
def test_json_decoders_raise_only_what_the_reader_turns_into_one_line(value):
    import json

    data = json.dumps(value).encode()
    for decode in (decoders.json_skeleton, decoders.json_transform, decoders.json_joints, decoders.json_parents):
        try:
            decode(data)
        except (decoders.DecodeError, KeyError, TypeError, AttributeError, ValueError):
            pass  # the reader's except clause (logs/reader.py): one line naming topic and message


# angles and targets: ordinary magnitudes, plus the non-finite values the learner must refuse
_reals = st.floats(-1e6, 1e6) | st.sampled_from([float("nan"), float("inf"), float("-inf")])


@PROPERTY
@given(st.lists(st.tuples(st.lists(_reals, min_size=4, max_size=4), st.lists(_reals, min_size=2, max_size=2)),
                min_size=1, max_size=6),
       st.sampled_from(["width", "curvature"]), st.floats(1e-6, 1e6))
def test_learner_refuses_or_stays_finite(examples, policy_kind, parameter):
    policy = FixedWidth(width=parameter) if policy_kind == "width" else FixedCurvature(curvature=parameter, max_width=1e4)
    learner = OffsetLearner(policy, learning_rate=1.0, regularization=0.0)
    for x, y in examples:
        x, y = np.asarray(x), np.asarray(y)
        try:
            learner.update(x, y)
        except LearnerParameterError:
            assert not (np.isfinite(x).all() and np.isfinite(y).all()), "a finite example was refused"
            continue
        assert np.isfinite(x).all() and np.isfinite(y).all(), "a non-finite example was accepted"
        probe = np.vstack([x, x + 0.1])
        assert np.isfinite(learner.predict(probe)).all()


# ----------------------------------------------------------------------------- the mutation corpus


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return build_base(tmp_path_factory.mktemp("fuzz_base"))


def test_corpus_is_seeded_and_large_enough(base):
    first = [(m.kind, m.name, m.data) for m in mutants(base, CORPUS_SIZE, seed=0)]
    again = [(m.kind, m.name, m.data) for m in mutants(base, CORPUS_SIZE, seed=0)]
    assert first == again and len(first) >= 300
    kinds = [kind for kind, _, _ in first]
    assert {k: kinds.count(k) for k in set(kinds)} == {"mcap": 104, "bag": 26, "db3": 26, "bvh": 52, "model": 52,
                                                       "config": 52, "urdf": 26, "examples": 26}
    assert len({data for _, _, data in first}) > 0.9 * len(first)  # mutants differ
    # issue 20's classes are all in the seeded corpus, and in its in-suite part
    names = [name for _, name, _ in first]
    for how in ("yaml:duplicate-key", "yaml:huge-name", "yaml:huge-key", "examples:time", "mcap:log-time",
                "mcap:huge-number"):
        assert any(name.startswith(how) for name in names), how
        assert any(name.startswith(how) for name in names[:IN_SUITE]), how


def test_mutation_corpus_in_process(base, tmp_path, capsys, monkeypatch):
    """Each mutant: exit 0, or exit 2 with one error line; no traceback, no long line, no Python
    warning, no silent loss (``fuzz_corpus.failure_of``), no partial file."""
    monkeypatch.setenv("COLUMNS", "200")
    failures, ran = [], 0
    for mutant in mutants(base, min(IN_SUITE, CORPUS_SIZE), seed=0):  # the first of the seeded order
        folder = tmp_path / f"m{mutant.index}"
        folder.mkdir()
        args = mutant.command(folder, base)
        monkeypatch.chdir(folder)
        code: object = 0
        with warnings.catch_warnings(record=True) as caught:  # pytest would keep them off stderr
            warnings.simplefilter("always")
            try:
                cli.main(args)
            except SystemExit as exc:
                code = exc.code
            except BaseException as exc:  # noqa: BLE001 - a crash is what this test looks for
                code = f"{type(exc).__name__}: {exc}"[:200]
        captured = capsys.readouterr()
        err = captured.err
        left = partial_files(folder)
        failure = failure_of(mutant, code, err, len(caught), captured.out)
        if failure or left:
            last = err.strip().splitlines()[-1][:300] if err.strip() else ""
            shown = f"{caught[0].category.__name__}: {caught[0].message}" if caught else last
            failures.append(f"#{mutant.index} {mutant.kind} {mutant.name[:80]}: {args[0]} -> {failure or code!r}; "
                            f"{shown}; partial {left}")
        shutil.rmtree(folder, ignore_errors=True)
        ran += 1
    assert not failures, f"{len(failures)} of {ran} mutants failed:\n" + "\n".join(failures[:20])
    assert ran == min(IN_SUITE, CORPUS_SIZE)
