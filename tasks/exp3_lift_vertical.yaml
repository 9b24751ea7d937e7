# Experiment 3 (paper §7): grip a 200 g box with vertical sides resting on a
# support and lift it 3 cm. (The executor starts with the paper's 10°
# misalignment; the plan is the nominal grasp.) Format: docs/task-format.md.
robot: ../robots/nao.yaml
box:
  mass: 0.2
  size: [0.10, 0.10, 0.10]
  mu: 0.8
grasp:
  box_pose: {position: [0.16, 0.0, 0.0]}
motion:
  goal:
    translation: [0.0, 0.0, 0.03]
nodes: 20
constraints:
  mode: rigid
  max_tilt_deg: 20
force:
  initial: 3.0
