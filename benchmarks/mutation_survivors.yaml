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
  kind: equivalent
  why: "the order of the per-joint magnitudes of one example: numpy's default sort is insertion sort, which is stable, below 17 elements, and an arm has at most 7-9 joints here; only exact ties could differ"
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
retarget_cli.study_stats.x_exact_non_inferiority__mutmut_60:
  kind: open
  why: "now killed by tests/test_oracles_stats.py::test_sign_flip_p_beyond_exact_enumeration_matches_the_full_enumeration_done_here (checked by planting the edit by hand; added after this run, so mutmut's verdict here predates it)"
retarget_cli.logs.reader.xǁ_Scanǁ_schema_decoder__mutmut_14:
  kind: open
  why: "now killed by tests/test_oracles_reader.py::test_a_named_topic_of_the_wrong_schema_names_it_and_the_valid_schemas (the whole message; checked by planting the edit and RetargetError(None)); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.bvh.x__scale__mutmut_14:
  kind: equivalent
  why: "float('NAN') is the same NaN as float('nan')"
retarget_cli.logs.bvh.x__scale__mutmut_42:
  kind: open
  why: "now killed by tests/test_logs_bvh.py::test_bvh_units_accept_a_standing_height_of_exactly_1_0_and_2_4_m (a rest height of exactly 1.0 m; 2.4 m for the upper end) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.bvh.x__up_axis__mutmut_1:
  kind: open
  why: "now killed by tests/test_logs_bvh.py::test_bvh_up_axis_is_hips_to_head_else_hips_to_neck (a neck leaning forward of the hips-to-head line) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.bvh.x_forward_kinematics__mutmut_54:
  kind: open
  why: "now killed by tests/test_logs_bvh.py::test_bvh_position_channels_replace_the_offset_in_world_positions (a root with Xposition Zposition only: no channel on an axis is 0, not the OFFSET; with all three channels the edit is overwritten, and through read_bvh a root's constant shift is removed by the placement) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.ros1.x__full_name__mutmut_13:
  kind: open
  why: "now killed by tests/test_logs_bags.py::test_a_ros1_type_decodes_under_either_spelling_with_same_package_fields (the pkg/Type spelling) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.ros1.x__full_name__mutmut_3:
  kind: open
  why: "now killed by tests/test_logs_bags.py::test_a_ros1_type_decodes_under_either_spelling_with_same_package_fields (pkg/msg/Type with a field typed relative to the package) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.ros1.x_read_tf_message__mutmut_33:
  kind: open
  why: "now killed by tests/test_logs_bags.py::test_invalid_utf8_in_a_ros1_frame_name_reads_as_replacement_characters (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.ros1.x_read_tf_message__mutmut_41:
  kind: open
  why: "now killed by tests/test_logs_bags.py::test_invalid_utf8_in_a_ros1_frame_name_reads_as_replacement_characters (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.ros1.x_skeleton__mutmut_11:
  kind: open
  why: "now killed by tests/test_logs_bags.py::test_a_ros1_type_decodes_under_either_spelling_with_same_package_fields (a nonstandard TFMessage definition goes to the generic decoder) (checked by planting the edit by hand); added after this run, so mutmut's verdict here predates it"
retarget_cli.model_io.x_check_robot__mutmut_14:
  kind: open
  why: "now killed by tests/test_model_io.py::test_a_model_for_another_robot_or_other_joints_is_refused_with_the_whole_message (the whole message, both joint lists; checked by planting the edit); added after this run, so mutmut's verdict here predates it"
retarget_cli.model_io.x_dump_model__mutmut_57:
  kind: open
  why: "now killed by tests/test_model_io.py::test_short_lists_and_mappings_are_written_on_one_line_in_flow_style (the file's documented look, now in model_io's docstring; checked by planting the edit); added after this run, so mutmut's verdict here predates it"
retarget_cli.model_io.xǁModelǁstepwise_predict__mutmut_2:
  kind: open
  why: "now killed by tests/test_model_io.py::test_stepwise_replay_of_a_batch_model_is_refused_with_the_whole_message (checked by planting RetargetError(None)); added after this run, so mutmut's verdict here predates it"
retarget_cli.robot.x__strict_xml__mutmut_7:
  kind: open
  why: "now killed by tests/test_urdf_check.py::test_each_broken_urdf_is_the_same_one_line_error_from_every_loader[root element not robot] (every URDF check's whole message; checked by planting RetargetError(None)); added after this run, so mutmut's verdict here predates it"
retarget_cli.skeleton.x__facing__mutmut_28:
  kind: open
  why: "now killed by tests/test_skeleton.py::test_the_left_right_check_judges_each_frame_by_its_own_distance_from_the_spine (checked by planting the edit: one norm over all frames judged the near ones and swapped the labels); added after this run, so mutmut's verdict here predates it"
retarget_cli.skeleton.x_operator_skeleton__mutmut_209:
  kind: equivalent
  why: "centre is a float64 array, so centre + np.asarray(body_shift) is float64 for any real numeric body_shift (int, bool, float32: checked, bit-identical to the float version); only non-numeric input (strings, Decimal) would differ"
retarget_cli.study_stats.x_rm_anova_two_way__mutmut_23:
  kind: open
  why: "now killed by tests/test_study_stats.py::test_unusable_input_is_refused_with_the_whole_message (every ValueError of study_stats, whole; checked by planting ValueError(None)); added after this run, so mutmut's verdict here predates it"
retarget_cli.logs.protowire.x__transform__mutmut_10:
  kind: equivalent
  why: "the -1 in axes[3:] marks an axis absent from the message; every reader of those offsets asks only offset >= 0 (_translation's overwrite check, _Reader's template rule), so -2 marks it just as well"
