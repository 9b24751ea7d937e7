# Experiment 2 (paper §7): a 100 g box with a known off-centre CoM moved up
# and back down. NAO's arms cannot lift the box without pitching it, so its
# orientation changes with the lift: the gravitational moment about the pads
# grows on the way up and shrinks on the way down, and the grip-force
# reference steps with it. Format: docs/task-format.md.
robot: ../robots/nao.yaml
box:
  mass: 0.1
  size: [0.10, 0.10, 0.10]
  com_offset: [0.03, 0.0, -0.03]  # known CoM, box frame: ahead of and below the centre
  mu: 0.8
grasp:
  box_pose: {position: [0.16, 0.0, 0.02]}
motion:
  via:
    - translation: [0.0, 0.0, 0.04]   # 4 cm up
  goal:
    translation: [0.0, 0.0, 0.0]      # back down
nodes: 20
constraints:
  mode: rigid
  max_tilt_deg: 20
force:
  initial: 2.0
