# Rethink Sawyer from RethinkRobotics' sawyer_robot sawyer_description, the maker's xacro: the chain ends
# at the fixed joint 'right_hand_camera', whose <axis xyz="0 0 0"> (tests/test_world_urdf.py).
schema_version: 1
name: sawyer
urdf: ../sawyer_robot/sawyer_description/urdf/sawyer.urdf.xacro
base_link: base
end_effector_link: right_hand_camera
arm_joints: [right_j0, right_j1, right_j2, right_j3]
operator:
  arm: right
  base_axes: {x: forward, y: left, z: up}
priors:
  natural:
    joints:
      right_j0: {shoulder_yaw: 1.0}
      right_j1: {shoulder_pitch: 1.0}
      right_j2: {upper_arm_twist: 1.0}
      right_j3: {elbow: 1.0}
default_prior: natural
