# The same Panda as panda.yaml, from the maker's own xacro (expanded by the xacro package; its
# arguments from xacro_args here and --xacro-arg on the command line).
schema_version: 1
name: panda_xacro
description: Franka Emika Panda (franka_ros franka_description), wall mount as iiwa14, right arm.
urdf: ../franka_ros/franka_description/robots/panda/panda.urdf.xacro
base_link: panda_link0
end_effector_link: panda_link8
arm_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
operator:
  arm: right
  base_axes: {x: left, y: up, z: forward}
priors:
  natural:
    description: the operator's shoulder angles onto J1..J3, the elbow negated onto J4, wrist at rest.
    joints:
      panda_joint1: {shoulder_yaw: 1.0}
      panda_joint2: {shoulder_pitch: 1.0}
      panda_joint3: {upper_arm_twist: 1.0}
      panda_joint4: {elbow: -1.0}
      panda_joint5: {constant: 0.0}
      panda_joint6: {constant: 1.57}
      panda_joint7: {constant: 0.78}
default_prior: natural
xacro_args: {hand: false}
limits:
  max_joint_speed: 2.175
