# USB-C cable picking (paper Sec. IV-A): a Panda grasps a USB-C cable's plug from a holder on the table.
# Smooth, weakly textured: a pale table, a matte grey holder, a white cable.
# World: z up, table top at z = 0, robot base at the origin.
name: cable_picking
description: Panda picks a USB-C cable plug out of a holder (smooth, weakly textured)
robot: pybullet_panda

textures:
  table: {kind: noise, color: [205, 200, 190], contrast: 0.05, scale_px: 28, seed: 11}
  holder: {kind: noise, color: [140, 144, 150], contrast: 0.04, scale_px: 40, seed: 12}
  mat: {kind: noise, color: [70, 92, 80], contrast: 0.05, scale_px: 48, seed: 13}

bodies:
  - {name: table, shape: box, size: [1.6, 1.2, 0.04], position: [0.4, 0.0, -0.02], texture: table}
  - {name: mat, shape: box, size: [0.30, 0.36, 0.002], position: [0.55, 0.0, 0.001], texture: mat,
     collision: false}
  # holder: a base block with two side walls and a narrow cradle the plug rests on (cable along world x)
  - {name: holder, shape: box, size: [0.08, 0.10, 0.02], position: [0.52, -0.03, 0.012], texture: holder}
  - {name: wall_left, parent: holder, shape: box, size: [0.08, 0.012, 0.012], position: [0.0, 0.044, 0.016],
     texture: holder}
  - {name: wall_right, parent: holder, shape: box, size: [0.08, 0.012, 0.012], position: [0.0, -0.044, 0.016],
     texture: holder}
  - {name: cradle, parent: holder, shape: box, size: [0.03, 0.006, 0.006], position: [-0.01, 0.0, 0.013],
     color: [0.45, 0.46, 0.48, 1]}
  - {name: label, parent: holder, shape: box, size: [0.02, 0.03, 0.0004], position: [0.028, 0.025, 0.0102],
     color: [0.85, 0.86, 0.80, 1], collision: false}
  # the cable: plug overmold on the cradle, metal shell pointing toward the robot, cable running to +x
  - {name: plug, parent: cradle, shape: box, size: [0.022, 0.012, 0.0065], position: [0.0, 0.0, 0.00625],
     color: [0.94, 0.94, 0.93, 1]}
  - {name: plug_shell, parent: plug, shape: box, size: [0.0066, 0.0083, 0.0024], position: [-0.0143, 0.0, 0.0],
     color: [0.75, 0.76, 0.78, 1], specular: 0.6}
  - {name: cable_1, parent: plug, shape: cylinder, radius: 0.002, length: 0.05, position: [0.036, 0.0, 0.0],
     rpy_deg: [0, 90, 0], color: [0.94, 0.94, 0.93, 1], collision: false}
  - {name: cable_2, parent: cable_1, shape: cylinder, radius: 0.002, length: 0.06, position: [0.008, 0.0, 0.053],
     rpy_deg: [0, -18, 0], color: [0.94, 0.94, 0.93, 1], collision: false}
  - {name: cable_3, parent: cable_2, shape: cylinder, radius: 0.002, length: 0.10, position: [0.0, 0.0, 0.078],
     rpy_deg: [0, 18, 0], color: [0.94, 0.94, 0.93, 1], collision: false}
  - {name: mug, shape: cylinder, radius: 0.04, length: 0.09, position: [0.66, 0.14, 0.045],
     color: [0.90, 0.90, 0.92, 1]}

# TCP 30 mm above the plug's centre, pointing down, fingers across the plug (along world y)
target: {relative_to: plug, position: [0.0, 0.0, 0.030], rpy_deg: [180, 0, 0]}
look_at: {relative_to: plug}
task:  # descend 28 mm so the fingertips straddle the overmold; the fingers' gap leaves ~1 mm either side
  axis_e: [0, 0, 1]
  length_mm: 28.0
  lateral_tol_mm: 1.0
  angle_tol_deg: 2.0
  speed_mm_s: 20.0
target_object: [holder, wall_left, wall_right, cradle, label, plug, plug_shell, cable_1]

occluders:  # a paper strip lying across the holder walls (visual only)
  occlusion_25:
    - {name: strip_25, parent: holder, shape: box, size: [0.015, 0.12, 0.0008], position: [0.0375, 0.0, 0.0227],
       color: [0.96, 0.96, 0.94, 1], collision: false}
  occlusion_50:
    - {name: strip_50, parent: holder, shape: box, size: [0.030, 0.12, 0.0008], position: [0.030, 0.0, 0.0227],
       color: [0.96, 0.96, 0.94, 1], collision: false}

dynamic:  # the holder (with the cable) is pushed by 3-5 cm and turned by up to 5 deg
  body: holder
  translation_mm: [30.0, 50.0]
  direction_deg: [0.0, 360.0]
  yaw_deg: 5.0
  nominal_mm: [0.0, 40.0]
