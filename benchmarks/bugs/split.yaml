seed: 4281401515
drawn: 2026-12-24 15:15 UTC
note: drawn with secrets.randbits(32) after all bugs in catalogue.yaml were written;
  random.Random(seed).shuffle of the ids in file order; first half trained
trained:
- anova-ss-bs-factor
- audit-focus-share-unsquared
- audit-side-effect-argmin
- clamped-frames-all-joints
- duration-unit
- exact-ties-excluded
- mcap-log-publish-swapped
- mean-interval-ddof
- median-period-unit
- model-prior-drops-offset
- noninf-t975-df
- operator-centre-reference
- operator-facing-comparison
- paired-ci-off-by-one
- reach-factor-formula
- replay-accel-time-base
- replay-fast-all-joints
- retargeter-example-time-unit
- simulate-frame-time-unit
- study-bottle-hand-exclusion
- sweep-per-joint-truthy
- sweep-used-ignores-dropped
- torso-fallback-reference
- wilson-centre
held_back:
- anova-ss-b-factor
- audit-unstable-sort
- batch-curvature-inf-norm
- body-frame-handedness
- bvh-cmu-unit
- dropped-frames-off-by-one
- example-tolerance-strict
- learner-sigma-from-width
- learner-term-curvature-sqrt
- linear-prior-bias-sign
- minimum-jerk-coefficient
- noninf-margin-sign
- paired-better-sign
- per-joint-reach-widest
- pose-error-wrong-norm
- rate-unit
- reach-uses-width-not-sigma
- replay-leading-gap-frame0
- shoulder-frame-bx-sign
- study-box-distance-inside
- study-poor-fraction-comparison
- sweep-cell-key-ignores-settings
- sweep-methods-cache-key
- wam-forearm-z-sign
- writer-sec-nsec-swapped
