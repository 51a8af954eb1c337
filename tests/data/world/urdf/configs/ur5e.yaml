# Universal Robots UR5e from ros-industrial's universal_robot ur_description (the maker's xacro
# expanded), for tests/test_world_urdf.py: replay draws its DAE visuals in their own colours.
# Upright on a table, as UR arms usually stand. The prior is a plain joint-for-angle map for the
# drawing tests, not tuned to an operator's motion.
schema_version: 1
name: ur5e
description: Universal Robots UR5e (ros-industrial universal_robot ur_description), upright, right arm.
urdf: ../universal_robot/ur_description/urdf/ur5e.urdf
base_link: base_link
end_effector_link: tool0
arm_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
operator:
  arm: right
  base_axes: {x: forward, y: left, z: up}
priors:
  natural:
    description: shoulder yaw onto the pan, shoulder pitch onto the lift, the elbow onto the elbow, wrist at rest.
    joints:
      shoulder_pan_joint: {shoulder_yaw: 1.0}
      shoulder_lift_joint: {shoulder_pitch: -1.0}
      elbow_joint: {elbow: 1.0}
      wrist_1_joint: {constant: -1.57}
      wrist_2_joint: {constant: 0.0}
      wrist_3_joint: {constant: 0.0}
default_prior: natural
