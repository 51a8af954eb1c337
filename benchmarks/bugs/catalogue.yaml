# A catalogue of realistic bugs (issue 21): each is one exact text replacement in one file, the kind of
# slip people make (a sign, an axis, a unit, a cache key, a timestamp field, a reference column, an
# off-by-one). benchmarks/bug_catalogue.py applies them one at a time to a copy of the tree and runs the
# whole suite; a bug is killed when the suite fails. `half` was assigned by a seeded shuffle AFTER every
# bug below was written (seed in benchmarks/bugs/split.yaml): tests were written only against the
# "trained" half; the "held_back" half is scored, never looked at while writing tests.
# kinds: sign, axis, unit, key, field, reference, window, formula, stability, boundary
bugs:
- id: anova-ss-b-factor
  file: retarget_cli/study_stats.py
  kind: formula
  find: "ss_b = float(n * a * ((m_b - grand) ** 2).sum())"
  replace: "ss_b = float(n * b * ((m_b - grand) ** 2).sum())"
- id: anova-ss-bs-factor
  file: retarget_cli/study_stats.py
  kind: formula
  find: "ss_bs = float(a * ((m_sb - m_b[None, :] - m_s[:, None] + grand) ** 2).sum())"
  replace: "ss_bs = float(b * ((m_sb - m_b[None, :] - m_s[:, None] + grand) ** 2).sum())"
- id: noninf-t975-df
  file: retarget_cli/study_stats.py
  kind: window
  find: "t975 = float(stats.t.ppf(0.975, n - 1))"
  replace: "t975 = float(stats.t.ppf(0.975, n))"
- id: noninf-margin-sign
  file: retarget_cli/study_stats.py
  kind: sign
  find: "res = stats.ttest_rel(t + m, r, alternative=\"greater\")"
  replace: "res = stats.ttest_rel(t - m, r, alternative=\"greater\")"
- id: mean-interval-ddof
  file: retarget_cli/study_stats.py
  kind: formula
  find: "v.std(ddof=1) / np.sqrt(v.size)"
  replace: "v.std(ddof=0) / np.sqrt(v.size)"
- id: exact-ties-excluded
  file: retarget_cli/study_stats.py
  kind: boundary
  find: "hits = int(np.count_nonzero(means >= observed - 1e-12))"
  replace: "hits = int(np.count_nonzero(means > observed + 1e-12))"
- id: wilson-centre
  file: retarget_cli/study_stats.py
  kind: formula
  find: "centre = (p + z * z / (2 * n)) / (1 + z * z / n)"
  replace: "centre = (p + z * z / (4 * n)) / (1 + z * z / n)"
- id: paired-better-sign
  file: retarget_cli/study_stats.py
  kind: sign
  find: "better_a = int(np.count_nonzero(nonzero < 0)) if lower_is_better else int(np.count_nonzero(nonzero > 0))"
  replace: "better_a = int(np.count_nonzero(nonzero > 0)) if lower_is_better else int(np.count_nonzero(nonzero < 0))"
- id: paired-ci-off-by-one
  file: retarget_cli/study_stats.py
  kind: window
  find: "ci=(float(d[k - 1]), float(d[n - k]))"
  replace: "ci=(float(d[k]), float(d[n - k - 1]))"
- id: example-tolerance-strict
  file: retarget_cli/session.py
  kind: boundary
  find: "return index.astype(np.int64), distance <= tolerance_ns, distance"
  replace: "return index.astype(np.int64), distance < tolerance_ns, distance"
- id: rate-unit
  file: retarget_cli/session.py
  kind: unit
  find: "rate = 1e9 / period"
  replace: "rate = 1e6 / period"
- id: duration-unit
  file: retarget_cli/session.py
  kind: unit
  find: "return float(self.times_ns[-1] - self.times_ns[0]) * 1e-9"
  replace: "return float(self.times_ns[-1] - self.times_ns[0]) * 1e-6"
- id: dropped-frames-off-by-one
  file: retarget_cli/logs/summary.py
  kind: window
  find: "np.maximum(np.floor(periods[long] / median + 0.5) - 1, 1)"
  replace: "np.maximum(np.floor(periods[long] / median + 0.5), 1)"
- id: median-period-unit
  file: retarget_cli/logs/summary.py
  kind: unit
  find: "\"median_period_ms\": median / 1e6,"
  replace: "\"median_period_ms\": median / 1e3,"
- id: writer-sec-nsec-swapped
  file: retarget_cli/logs/writer.py
  kind: field
  find: "return t // _NS, t % _NS"
  replace: "return t % _NS, t // _NS"
- id: operator-facing-comparison
  file: retarget_cli/logs/operator.py
  kind: sign
  find: "facing = float(np.mean(cos[judged] < FACING_COS))"
  replace: "facing = float(np.mean(cos[judged] > FACING_COS))"
- id: operator-centre-reference
  file: retarget_cli/logs/operator.py
  kind: reference
  find: "centres = np.where(np.isfinite(shoulders).all(axis=1)[:, None], shoulders, positions[:, _TORSO])"
  replace: "centres = np.where(np.isfinite(shoulders).all(axis=1)[:, None], shoulders, positions[:, _NECK])"
- id: simulate-frame-time-unit
  file: retarget_cli/simulate.py
  kind: unit
  find: "np.round(np.arange(frames) * (1e9 / options.rate_hz)).astype(np.int64)"
  replace: "np.round(np.arange(frames) * (1e9 / options.rate_hz / 2)).astype(np.int64)"
- id: minimum-jerk-coefficient
  file: retarget_cli/simulate.py
  kind: formula
  find: "10 * t**3 - 15 * t**4 + 6 * t**5"
  replace: "10 * t**3 - 15 * t**4 + 5 * t**5"
- id: body-frame-handedness
  file: retarget_cli/skeleton.py
  kind: sign
  find: "    x = np.cross(y, z)\n    frame = np.stack([x, y, z], axis=-1)"
  replace: "    x = np.cross(z, y)\n    frame = np.stack([x, y, z], axis=-1)"
- id: wam-forearm-z-sign
  file: retarget_cli/skeleton.py
  kind: sign
  find: "z = -s2 * b2[:, 0] + c2 * b2[:, 2]"
  replace: "z = s2 * b2[:, 0] + c2 * b2[:, 2]"
- id: shoulder-frame-bx-sign
  file: retarget_cli/skeleton.py
  kind: sign
  find: "bx = c1 * b[:, 0] + s1 * b[:, 1]"
  replace: "bx = c1 * b[:, 0] - s1 * b[:, 1]"
- id: torso-fallback-reference
  file: retarget_cli/skeleton.py
  kind: reference
  find: "(\"torso\", (\"left_hip\", \"right_hip\"))"
  replace: "(\"torso\", (\"left_hip\", \"left_hip\"))"
- id: linear-prior-bias-sign
  file: retarget_cli/priors.py
  kind: sign
  find: "lambda x: x @ self.matrix.T + self.bias"
  replace: "lambda x: x @ self.matrix.T - self.bias"
- id: model-prior-drops-offset
  file: retarget_cli/priors.py
  kind: formula
  find: "lambda x: self.base.predict(x) + self.offset.predict(x)"
  replace: "lambda x: self.base.predict(x)"
- id: sweep-methods-cache-key
  file: retarget_cli/sweep.py
  kind: key
  find: "json.dumps([prior, settings], sort_keys=True)"
  replace: "json.dumps([prior], sort_keys=True)"
- id: sweep-cell-key-ignores-settings
  file: retarget_cli/sweep.py
  kind: key
  find: "text = json.dumps([key, prior, method.as_dict(), settings], sort_keys=True)"
  replace: "text = json.dumps([key, prior, method.as_dict()], sort_keys=True)"
- id: sweep-per-joint-truthy
  file: retarget_cli/sweep.py
  kind: key
  find: "\"per_joint\": kernel.get(\"per_joint\") == \"per-joint\"}"
  replace: "\"per_joint\": bool(kernel.get(\"per_joint\"))}"
- id: sweep-used-ignores-dropped
  file: retarget_cli/sweep.py
  kind: reference
  find: "used = np.flatnonzero(ex.used & np.isfinite(ex.x).all(axis=1))"
  replace: "used = np.flatnonzero(np.isfinite(ex.x).all(axis=1))"
- id: study-poor-fraction-comparison
  file: retarget_cli/study.py
  kind: sign
  find: "poor = bool(rng.uniform() < params.poor_fraction)"
  replace: "poor = bool(rng.uniform() > params.poor_fraction)"
- id: study-bottle-hand-exclusion
  file: retarget_cli/study.py
  kind: sign
  find: "away = np.linalg.norm(pts - hand, axis=-1) > 0.1"
  replace: "away = np.linalg.norm(pts - hand, axis=-1) < 0.1"
- id: study-box-distance-inside
  file: retarget_cli/study.py
  kind: formula
  find: "inside = np.minimum(q.max(axis=-1), 0.0)"
  replace: "inside = np.maximum(q.max(axis=-1), 0.0)"
- id: reach-uses-width-not-sigma
  file: retarget_cli/compare.py
  kind: unit
  find: "reach = REACH_FACTOR / np.sqrt(widths)"
  replace: "reach = REACH_FACTOR / widths"
- id: clamped-frames-all-joints
  file: retarget_cli/compare.py
  kind: axis
  find: "return int(np.count_nonzero(outside.any(axis=1) & ok))"
  replace: "return int(np.count_nonzero(outside.all(axis=1) & ok))"
- id: per-joint-reach-widest
  file: retarget_cli/compare.py
  kind: reference
  find: "widths = widths.min(axis=1)"
  replace: "widths = widths.max(axis=1)"
- id: replay-accel-time-base
  file: retarget_cli/replay.py
  kind: window
  find: "accel = np.diff(speed, axis=0) / np.diff(mid)[:, None]"
  replace: "accel = np.diff(speed, axis=0) / dt[1:, None]"
- id: replay-fast-all-joints
  file: retarget_cli/replay.py
  kind: axis
  find: "fast = (np.abs(trajectory.speed) > max_joint_speed).any(axis=1)"
  replace: "fast = (np.abs(trajectory.speed) > max_joint_speed).all(axis=1)"
- id: replay-leading-gap-frame0
  file: retarget_cli/replay.py
  kind: reference
  find: "last_valid[last_valid < 0] = int(np.argmax(valid))"
  replace: "last_valid[last_valid < 0] = 0"
- id: audit-side-effect-argmin
  file: retarget_cli/audit.py
  kind: sign
  find: "joint = int(np.argmax(delta[j]))"
  replace: "joint = int(np.argmin(delta[j]))"
- id: audit-focus-share-unsquared
  file: retarget_cli/audit.py
  kind: formula
  find: "share = np.cumsum(magnitude[order] ** 2) / total"
  replace: "share = np.cumsum(magnitude[order]) / total"
- id: audit-unstable-sort
  file: retarget_cli/audit.py
  kind: stability
  find: "order = np.argsort(-magnitude, kind=\"stable\")"
  replace: "order = np.argsort(-magnitude)"
- id: retargeter-example-time-unit
  file: retarget_cli/retargeter.py
  kind: unit
  find: "t_s = (np.asarray(ex.times_ns, dtype=np.int64) - t0) * 1e-9"
  replace: "t_s = (np.asarray(ex.times_ns, dtype=np.int64) - t0) * 1e-6"
- id: pose-error-wrong-norm
  file: retarget_cli/retargeter.py
  kind: formula
  find: "return float(np.linalg.norm(diff, axis=1).mean())"
  replace: "return float(np.abs(diff).sum(axis=1).mean())"
- id: learner-term-curvature-sqrt
  file: retarget_cli/learner.py
  kind: unit
  find: "curv = float(np.max(np.abs(a) * w))"
  replace: "curv = float(np.max(np.abs(a) * np.sqrt(w)))"
- id: learner-sigma-from-width
  file: retarget_cli/learner.py
  kind: unit
  find: "return 1.0 / np.sqrt(self.widths)"
  replace: "return 1.0 / self.widths"
- id: batch-curvature-inf-norm
  file: retarget_cli/learner.py
  kind: formula
  find: "mag = np.abs(A) if policy.per_joint else np.linalg.norm(A, axis=1)"
  replace: "mag = np.abs(A) if policy.per_joint else np.abs(A).max(axis=1)"
- id: mcap-log-publish-swapped
  file: retarget_cli/logs/mcap_records.py
  kind: field
  find: "channel, sequence, log_time, publish_time = unpack_message(data, start)"
  replace: "channel, sequence, publish_time, log_time = unpack_message(data, start)"
- id: bvh-cmu-unit
  file: retarget_cli/logs/bvh.py
  kind: unit
  find: "\"cmu\": 0.0254 / 0.45"
  replace: "\"cmu\": 0.0254 * 0.45"
- id: reach-factor-formula
  file: retarget_cli/compare.py
  kind: formula
  find: "REACH_FACTOR = math.sqrt(2.0 * math.log(10.0))"
  replace: "REACH_FACTOR = math.sqrt(math.log(10.0))"
