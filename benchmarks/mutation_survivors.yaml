# Why each surviving mutant of benchmarks/mutation_report.md's sample survives: read by
# `python benchmarks/mutation_sample.py report`. kind: equivalent (no test can tell it from the
# original; why says why) or open (a real gap; why says what test would kill it). A survivor not
# listed here is reported as open, "not yet read".

retarget_cli.learner.x_second_derivatives__mutmut_12:
  kind: equivalent
  why: "the zero-term early return is a shortcut: with C of shape (0, d_in) the einsums over m = 0 give the same zeros of shape (p, k, d_out)"
retarget_cli.study_stats.x__effect__mutmut_38:
  kind: equivalent
  why: "float('NAN') is the same NaN as float('nan')"
retarget_cli.study_stats.x_non_inferiority__mutmut_12:
  kind: equivalent
  why: "np.asarray(reference) of the numbers the study passes: the differences, means and sign flips are float either way (integer input gives the same float results)"
retarget_cli.study_stats.x_non_inferiority__mutmut_14:
  kind: equivalent
  why: "as x_non_inferiority__mutmut_12: dropping dtype=float changes no result for numeric input"
retarget_cli.logs.reader.xǁ_SkeletonStreamǁ_evidence__mutmut_37:
  kind: equivalent
  why: "readings counts every user id in the frames (np.unique of users) and the pool is drawn from those ids, so the default of readings.get is never used"
retarget_cli.logs.reader.xǁ_SkeletonStreamǁ_evidence__mutmut_4:
  kind: equivalent
  why: "user_times holds Python ints of nanoseconds: np.asarray makes int64 with or without the dtype"
