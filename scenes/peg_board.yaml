# Peg board (zero-shot scene, issue 24): a Panda holds a round peg above one hole of a peg-in-hole test board.
# No stand-in was ever trained on this scene: it measures how far the model's pair reading carries to a scene
# it has not seen (the paper's limitation 1). A wooden board with a 4 x 3 grid of holes in metal bushings,
# a few fasteners and labels, on a grey bench mat. World: z up, table top at z = 0, robot base at the origin.
name: peg_board
description: Panda inserts a round peg into a hole of a peg board (never trained on)
robot: pybullet_panda

textures:
  table: {kind: noise, color: [120, 122, 126], contrast: 0.08, scale_px: 20, seed: 31}
  wood: {kind: brushed, color: [176, 134, 88], contrast: 0.22, scale_px: 6, seed: 32}
  steel: {kind: brushed, color: [168, 170, 174], contrast: 0.12, scale_px: 3, seed: 33}

bodies:
  - {name: table, shape: box, size: [1.6, 1.2, 0.04], position: [0.4, 0.0, -0.02], texture: table}
  - {name: board, shape: box, size: [0.24, 0.18, 0.02], position: [0.55, 0.02, 0.01], texture: wood}
  # the holes: dark discs in steel bushings, 6 cm apart; the target is hole_b2
  - {name: bush_a1, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [-0.06, -0.06, 0.0103], texture: steel}
  - {name: bush_a2, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.0, -0.06, 0.0103], texture: steel}
  - {name: bush_a3, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.06, -0.06, 0.0103], texture: steel}
  - {name: bush_b1, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [-0.06, 0.0, 0.0103], texture: steel}
  - {name: bush_b2, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.0, 0.0, 0.0103], texture: steel}
  - {name: bush_b3, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.06, 0.0, 0.0103], texture: steel}
  - {name: bush_c1, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [-0.06, 0.06, 0.0103], texture: steel}
  - {name: bush_c2, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.0, 0.06, 0.0103], texture: steel}
  - {name: bush_c3, parent: board, shape: cylinder, radius: 0.009, length: 0.001, position: [0.06, 0.06, 0.0103], texture: steel}
  - {name: hole_b2, parent: bush_b2, shape: cylinder, radius: 0.0052, length: 0.0002, position: [0.0, 0.0, 0.0006],
     color: [0.03, 0.03, 0.03, 1], collision: false}
  - {name: hole_a1, parent: bush_a1, shape: cylinder, radius: 0.0052, length: 0.0002, position: [0.0, 0.0, 0.0006],
     color: [0.03, 0.03, 0.03, 1], collision: false}
  - {name: hole_a3, parent: bush_a3, shape: cylinder, radius: 0.0052, length: 0.0002, position: [0.0, 0.0, 0.0006],
     color: [0.03, 0.03, 0.03, 1], collision: false}
  - {name: hole_c1, parent: bush_c1, shape: cylinder, radius: 0.0052, length: 0.0002, position: [0.0, 0.0, 0.0006],
     color: [0.03, 0.03, 0.03, 1], collision: false}
  - {name: hole_c3, parent: bush_c3, shape: cylinder, radius: 0.0052, length: 0.0002, position: [0.0, 0.0, 0.0006],
     color: [0.03, 0.03, 0.03, 1], collision: false}
  - {name: label_row, parent: board, shape: box, size: [0.16, 0.012, 0.0003], position: [0.0, -0.082, 0.0102],
     color: [0.95, 0.95, 0.92, 1], collision: false}
  - {name: label_tag, parent: board, shape: box, size: [0.03, 0.02, 0.0003], position: [0.095, 0.03, 0.0102],
     color: [0.90, 0.20, 0.15, 1], collision: false}
  - {name: clamp, shape: box, size: [0.04, 0.03, 0.03], position: [0.40, -0.06, 0.015], color: [0.15, 0.30, 0.65, 1]}
  - {name: fixture, shape: box, size: [0.02, 0.2, 0.04], position: [0.69, 0.02, 0.02], color: [0.35, 0.36, 0.38, 1]}

scatter:
  - name: screw
    parent: board
    count: 24
    top_z: 0.01
    region: [[-0.115, -0.085], [0.115, 0.085]]
    keepout:  # the hole grid
      - [-0.075, -0.075, 0.075, 0.075]
    size_min: [0.003, 0.003, 0.001]
    size_max: [0.008, 0.008, 0.003]
    cylinder_fraction: 0.7
    colors: [[0.7, 0.7, 0.72, 1], [0.2, 0.2, 0.22, 1], [0.8, 0.65, 0.3, 1]]
    seed: 34

# the peg in the gripper, TCP frame: a steel cylinder along the TCP z axis, its tip 40 mm below the TCP
held:
  - {name: peg, shape: cylinder, radius: 0.0048, length: 0.05, position: [0.0, 0.0, 0.015], texture: steel}

# TCP 60 mm above the centre hole (the peg's tip 20 mm above it), pointing down
target: {relative_to: bush_b2, position: [0.0, 0.0, 0.060], rpy_deg: [180, 0, 0]}
look_at: {relative_to: bush_b2}
task:  # push 30 mm down: the tip enters 10 mm; the hole leaves 0.4 mm
  axis_e: [0, 0, 1]
  length_mm: 30.0
  lateral_tol_mm: 0.4
  angle_tol_deg: 1.0
  speed_mm_s: 20.0
target_object: [board, bush_b2, hole_b2]
