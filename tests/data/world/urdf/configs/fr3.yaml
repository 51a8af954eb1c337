# Franka Research 3 from Franka's current franka_description (the maker's xacro expanded with hand:=false),
# for tests/test_world_urdf.py: only link1's DAE is copied (the snapshot fetched lacks link0, link6 and
# link7), so replay draws it in its material's colour and the other links as stand-ins. Mounted as panda.yaml.
schema_version: 1
name: fr3
description: Franka Research 3 (franka_description), wall mount as iiwa14, right arm.
urdf: ../franka_description/franka_description/robots/fr3/fr3.urdf
base_link: fr3_link0
end_effector_link: fr3_link8
arm_joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
operator:
  arm: right
  base_axes: {x: left, y: up, z: forward}
priors:
  natural:
    description: the operator's shoulder angles onto J1..J3, the elbow negated onto J4, wrist at rest.
    joints:
      fr3_joint1: {shoulder_yaw: 1.0}
      fr3_joint2: {shoulder_pitch: 1.0}
      fr3_joint3: {upper_arm_twist: 1.0}
      fr3_joint4: {elbow: -1.0}
      fr3_joint5: {constant: 0.0}
      fr3_joint6: {constant: 1.57}
      fr3_joint7: {constant: 0.78}
default_prior: natural
limits:
  max_joint_speed: 2.175
