# Experiment 1 (paper §7): a 100 g box moved sideways to the robot's right
# and back to the middle, tracking a 2 N grip force.
# Format: docs/task-format.md. Units: m, kg, N, s; fields in degrees end in _deg.
robot: ../robots/nao.yaml
box:
  mass: 0.1
  size: [0.10, 0.10, 0.10]     # depth, width between the pads, height
  mu: 0.8
grasp:
  box_pose: {position: [0.16, 0.0, 0.02]}
motion:
  via:
    - translation: [0.0, -0.04, 0.0]   # 4 cm to the robot's right
  goal:
    translation: [0.0, 0.0, 0.0]       # back to the middle
nodes: 20
constraints:
  mode: rigid
  max_tilt_deg: 15
force:
  initial: 2.0
