# Franka Emika Panda from franka_ros's franka_description (the maker's xacro expanded, no hand), for
# tests/test_world_urdf.py: replay draws its DAE visuals in their own colours. Mounted as
# configs/iiwa14.yaml mounts the iiwa (the Panda's first four joints turn as the iiwa's do); the
# prior maps the operator's elbow with gain -1 onto the Panda's negative-only J4.
schema_version: 1
name: panda
description: Franka Emika Panda (franka_ros franka_description), wall mount as iiwa14, right arm.
urdf: ../franka_ros/franka_description/robots/panda/panda.urdf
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
limits:
  max_joint_speed: 2.175
