# Kinova Gen3 7-DOF from Kinova's ros_kortex kortex_description, the maker's URDF as shipped: its fixed
# joint 'end_effector' has <axis xyz="0 0 0"> (tests/test_world_urdf.py). Meshes not shipped here.
schema_version: 1
name: gen3
urdf: ../ros_kortex/kortex_description/arms/gen3/7dof/urdf/GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf
base_link: base_link
end_effector_link: end_effector_link
arm_joints: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
operator:
  arm: right
  base_axes: {x: forward, y: left, z: up}
priors:
  natural:
    joints:
      joint_1: {shoulder_yaw: 1.0}
      joint_2: {shoulder_pitch: 1.0}
      joint_3: {upper_arm_twist: 1.0}
      joint_4: {elbow: 1.0}
      joint_5: {constant: 0.0}
      joint_6: {constant: 0.0}
      joint_7: {constant: 0.0}
default_prior: natural
