# The peer study's benchmark problem (planner issue), kept as a fixture for
# `cargo bench --bench plan` and the peer-parity test. Normal mode with the
# peer's exact rows on nodes 2..N-1: T_L - T_R = (0, 0.10, 0) m in the torso
# frame and each pad normal's two components orthogonal to its start normal
# (n_L = (0,-1,0), n_R = (0,1,0)) held at zero; the paper's cost without rest
# smoothing, Q_q = 1, Q_u = 100; no collision rows. The peer's optimal cost:
# 4.042324 (N = 10), 4.074239 (N = 20), 4.075673 (N = 40 and 80).
robot: peer_nao.yaml
box:
  mass: 0.1
  size: [0.10, 0.10, 0.10]
grasp:
  joints:
    LShoulderPitch: 1.087419
    LShoulderRoll: 0.187506
    LElbowYaw: -1.490980
    LElbowRoll: -1.172975
    LWristYaw: -0.203603
    RShoulderPitch: 1.087681
    RShoulderRoll: -0.185713
    RElbowYaw: 1.491916
    RElbowRoll: 1.173664
    RWristYaw: 0.201593
motion:
  goal_joints:
    LShoulderPitch: 1.108213
    LShoulderRoll: -0.195569
    LElbowYaw: -1.637736
    LElbowRoll: -1.245161
    LWristYaw: 0.206569
    RShoulderPitch: 0.879530
    RShoulderRoll: -0.631967
    RElbowYaw: 0.948424
    RElbowRoll: 0.898343
    RWristYaw: 0.855849
nodes: 20
weights: {q: 1.0, u: 100.0}
constraints:
  mode: normal
  collision: false
  rest_smoothing: false
  relative_translation: [0.0, 0.10, 0.0]
  # The peer's NLP lets each pad spin about its normal: accept the ~20°
  # relative twist it plans (docs/planner.md#relative-pad-twist).
  max_pad_twist_deg: 180
  normals:
    left: [0.0, -1.0, 0.0]
    right: [0.0, 1.0, 0.0]
