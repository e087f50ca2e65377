# Hand–eye calibration target (docs/hand_eye.md): a ChArUco board flat on the table in front of a Panda.
# The board is a thin box mesh (charuco_board.obj, its top face UV-mapped 0..1) carrying the board image
# (charuco_board.png: 7x5 squares of 25 mm, 18 mm DICT_5X5_100 markers, 8 mm margin, 8 px/mm). Both come from
# `vgmvs calibrate board configs/calibrate/hand_eye_panda.yaml --out scenes --name charuco_board`; the test
# tests/core/test_hand_eye.py checks that they match that config's board.
# Mesh frame: origin at the pattern centre on the printed face, x along the board's columns, z up.
name: charuco_board
description: ChArUco board on a table, for vgmvs calibrate hand-eye
robot: pybullet_panda

textures:
  table: {kind: noise, color: [150, 140, 125], contrast: 0.08, scale_px: 28, seed: 21}
  board: {kind: image, path: charuco_board.png}

bodies:
  - {name: table, shape: box, size: [1.6, 1.2, 0.04], position: [0.4, 0.0, -0.02], texture: table}
  # printed side up, columns along world -y: from the start pose the board reads as printed
  - {name: board, shape: mesh, mesh: charuco_board.obj, texture: board, color: [1, 1, 1, 1],
     position: [0.5, 0.0, 0.003], rpy_deg: [0, 0, -90], collision: false}

# TCP pose whose camera (nominal mount) sees the board centre 0.36 m away, in the upper half of the image
# (plan.image_region of configs/calibrate/hand_eye_panda.yaml): the planner starts here
target: {position: [0.4557, 0.0, 0.2568], rpy_deg: [180, -11.7, 0]}
look_at: {relative_to: board}
