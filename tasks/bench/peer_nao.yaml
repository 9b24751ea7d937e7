# Robot configuration of the peer study's benchmark problem (issue: planner):
# padgrip's NAO model with the peer's pad frames, defined from the wrist:
# gripper = wrist + (0.05775, 0, -0.01231) left / (0.05775, 0, -0.01213) right
# (upstream's right-hand value), then the pad origin 0.07 m along the
# gripper's -z, pad axes = gripper axes rotated by pi about x.
urdf: ../../robots/nao.urdf
base_link: torso
arms:
  left:
    joints: [LShoulderPitch, LShoulderRoll, LElbowYaw, LElbowRoll, LWristYaw]
    pad: {link: l_wrist, xyz: [0.05775, 0.0, -0.08231], rpy: [3.141592653589793, 0.0, 0.0]}
  right:
    joints: [RShoulderPitch, RShoulderRoll, RElbowYaw, RElbowRoll, RWristYaw]
    pad: {link: r_wrist, xyz: [0.05775, 0.0, -0.08213], rpy: [3.141592653589793, 0.0, 0.0]}
