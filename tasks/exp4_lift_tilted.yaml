# Experiment 4 (paper §7): as experiment 3 with a 200 g box whose gripped
# sides are tilted 15° from vertical (the box narrows towards the top), so
# the pads press along normals tilted 15° below horizontal.
# Format: docs/task-format.md.
robot: ../robots/nao.yaml
box:
  mass: 0.2
  size: [0.10, 0.10, 0.10]       # width between the pads at mid-height
  side_tilt_deg: 15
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
