# Why each surviving mutant of benchmarks/mutation_report.md's sample survives: read by
# `python benchmarks/mutation_sample.py report`. kind: equivalent (no test can tell it from the
# original; why says why), acceptable (it differs only where either behaviour is right) or open (a
# real gap; why says what test would kill it). A survivor not listed here is reported as open, "not
# yet read". Notes on mutants outside the current sample are kept: a module's sample is redrawn when
# its count of mutants changes, and an old note is read again if its mutant is drawn again.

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
retarget_cli.compare.x_dominance__mutmut_24:
  kind: equivalent
  why: "numpy reads a sort kind by its first letter, case-insensitively: 'STABLE' is 'stable'"
retarget_cli.compare.x_dominance__mutmut_49:
  kind: equivalent
  why: "family_points returns labels, xs and ys of one length: p[1] (xs) is empty exactly when p[2] (ys) is"
retarget_cli.replay.x_build_replay__mutmut_88:
  kind: equivalent
  why: "the empty example-pose arrays when there are no examples: zero rows either way, nothing reads their last axis"
retarget_cli.replay.x_hold_gaps__mutmut_3:
  kind: equivalent
  why: "hold_gaps is given float joint angles (NaN marks a gap, so they are float already): dtype=float changes nothing"
retarget_cli.replay.x_nearest_frames__mutmut_13:
  kind: equivalent
  why: "without the lower clip, a time before the first frame gets after = 0 and before = -1 (the last frame); the first frame is always nearer than the last for sorted frame times, so frame 0 is chosen as before"
retarget_cli.study_stats.x_paired_comparison__mutmut_94:
  kind: equivalent
  why: "the extra candidate k = n//2 + 1 has coverage 1 - 2 F(n//2; n, 1/2) <= 0 below any level, so the loop breaks on it and keeps the previous k"
retarget_cli.compare.x_sweep_grids__mutmut_81:
  kind: equivalent
  why: "correction sizes are float rad already (correction_sizes_of): np.asarray(sizes).tolist() gives the same floats with or without dtype=float"
retarget_cli.replay.x_hold_gaps__mutmut_29:
  kind: equivalent
  why: "the next line replaces every negative last_valid (leading gap frames) with the first valid frame, so -1 and -2 give the same result; with no valid frame at all the function raises first"
retarget_cli.audit.x_audit_training__mutmut_58:
  kind: equivalent
  why: "with no used example audit_examples is not called (flags = []), so the shape of the unused empty prior_x is never read"
retarget_cli.audit.x_audit_training__mutmut_60:
  kind: equivalent
  why: "limits come from the robot (RobotLimits, float with +-inf): np.asarray gives the same float array with or without dtype=float"
retarget_cli.audit.x_check_side_effect__mutmut_14:
  kind: open
  why: "re-judged 2026-12-24 (issue 21): NOT equivalent. numpy's default sort is not guaranteed stable below 17 elements (on an AVX-512 machine it dispatches to a SIMD sort), so when residuals tie the audit can name a different side-effect joint; the sort stays kind='stable' and needs a test with tied residuals"
retarget_cli.robot.x__axis_frame__mutmut_10:
  kind: equivalent
  why: "the z-axis shortcut is a speed-up: without it the general branch returns a rotation about z (S e_z = e_z), which the step's unframe undoes, so poses agree to 1e-15"
retarget_cli.robot.x__build_steps__mutmut_18:
  kind: equivalent
  why: "the base step's kind is only compared with 'prismatic' and 'revolute'; any other string is a fixed step"
retarget_cli.robot.x__make_step__mutmut_23:
  kind: equivalent
  why: "comparing the 3x3 S with eye(4) is always unequal, so an identity unframe is stored and applied: the same poses, one extra matrix product"
retarget_cli.model_io.xǁ_Readerǁget__mutmut_41:
  kind: equivalent
  why: "the fallback name of a kind not in _KIND_NAMES: every kind= in model_io (int, float, str, list, dict, bool) is in it"
retarget_cli.skeleton.x_arm_angles_from_positions__mutmut_5:
  kind: equivalent
  why: "every operation on the positions upcasts to float: integer coordinates (millimetres as int64, tried) give the same angles with or without dtype=float"
retarget_cli.audit.x__after_checks__mutmut_71:
  kind: equivalent
  why: "_after_checks runs right after learner.update, which always appends a term (a zero correction too; a budget keeps budget - 1 and appends), so n_terms >= 1 and the else branch is unreachable"
retarget_cli.skeleton.x_body_frames__mutmut_59:
  kind: acceptable
  why: "> or >= at a spine of exactly MIN_SEGMENT_M (1 mm): a boundary of measure zero that no tracker reading lands on; either choice is sound (the constant's comment now says which one the code makes)"
retarget_cli.skeleton.x_angles_from_directions__mutmut_5:
  kind: equivalent
  why: "u comes as float unit directions (body_frames' products, or float arrays from the caller); without dtype=float the arithmetic upcasts integer input to float just the same"
retarget_cli.model_io.x_dump_model__mutmut_63:
  kind: equivalent
  why: "PyYAML's line width 1 << 30 or 2 << 30: both far beyond any line a model file holds (the limit only stops wrapping), so the bytes are the same"
retarget_cli.robot.x__axis_frame__mutmut_7:
  kind: acceptable
  why: "numpy's default atol (1e-8) would take an axis within 1e-8 of z as z itself: poses then move by under 1e-8 m per metre of link, below any tolerance a URDF's axis carries"
retarget_cli.skeleton.x_wam_directions__mutmut_28:
  kind: equivalent
  why: "the stacked components are 1-D (F,) arrays, so axis=-1 and axis=+1 name the same (last) axis of the (F, 3) result"
retarget_cli.study_stats.x_paper_checks__mutmut_41:
  kind: equivalent
  why: "p_at's two_sided is only tested for truth (0.975 if two_sided else 0.95): None and False are both false"
retarget_cli.logs.bvh.x__scale__mutmut_14:
  kind: equivalent
  why: "float('NAN') is the same NaN as float('nan')"
retarget_cli.skeleton.x_operator_skeleton__mutmut_209:
  kind: equivalent
  why: "centre is a float64 array, so centre + np.asarray(body_shift) is float64 for any real numeric body_shift (int, bool, float32: checked, bit-identical to the float version); only non-numeric input (strings, Decimal) would differ"
retarget_cli.logs.protowire.x__transform__mutmut_10:
  kind: equivalent
  why: "the -1 in axes[3:] marks an axis absent from the message; every reader of those offsets asks only offset >= 0 (_translation's overwrite check, _Reader's template rule), so -2 marks it just as well"
retarget_cli.sweep.x_evaluate_task__mutmut_14:
  kind: open
  rejudged: "2026-12-24 (issue 21): NOT equivalent: skipping the block evaluation path is a behaviour change (another code path, other cost, other failure handling), whatever the rows; left open until a test pins which path ran"
  why: "without methods compare_kernels_adapter returns the default MethodSettings, not metric dicts: {**metrics} then raises TypeError, which the except sends to the method-by-method path, and that path gives the same rows; only the cost differs (each method sets the session's far grid up again), which bench_sweep measures"
retarget_cli.model_io.x__read_snapshots__mutmut_199:
  kind: equivalent
  why: "snapshots_from_history casts numbers with np.asarray(numbers, dtype=int) itself, and the numbers read here are ints (r.get(..., kind=int)), so the dtype given here changes nothing"
retarget_cli.logs.cdr.x__normalise_type__mutmut_23:
  kind: acceptable
  why: "split and rsplit agree on every name with at most three parts (pkg/Type, pkg/msg/Type: name after the first '/' has at most one '/'); they differ only for four or more parts (pkg/msg/x/Type), which ROS does not allow (mcap_ros2 refuses it as InvalidResourceName, rosbags reads it): the original normalises it to pkg/Type and takes the fast path, the mutant sees a nonstandard layout and leaves the schema to the generic decoder; for an invalid type name either is right"
retarget_cli.logs.cdr.x_read_tf_message__mutmut_12:
  kind: acceptable
  why: "a transform takes at least 72 bytes (stamp 8, two string lengths 8, seven doubles 56), so a count equal to the message length (>= 8) is always malformed; the original then fails in the loop (struct's or 'string runs past the end of the message'), the mutant at once with 'transform count N larger than the message': both are one-line DecodeErrors that truly describe the message"
retarget_cli.logs.protobuf.x__transforms_of__mutmut_1:
  kind: equivalent
  why: "no key or value of SCHEMA_ALIASES is foxglove.FrameTransform, so SCHEMA_ALIASES.get(name, name) == FRAME_TRANSFORM exactly when name == FRAME_TRANSFORM, which is what get(None, name) (always name) compares"
retarget_cli.logs.ros1.x_read_tf_message__mutmut_5:
  kind: equivalent
  why: "struct.unpack_from's offset defaults to 0: the same read"
retarget_cli.robot.x__read_mesh_or_error__mutmut_62:
  kind: equivalent
  why: "trimesh computes vertex_normals as float64 whatever the vertices' dtype (float32 vertices tried), so np.asarray gives the same float array with or without dtype=float"
retarget_cli.robot.x_rotation_to_quaternion_xyzw__mutmut_151:
  kind: equivalent
  why: "quat's last axis has 4 components (x, y, z, w): the slice 3:5 stops at the end and is 3:4, the w component, as before"
