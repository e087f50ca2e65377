# USB-C cable insertion (paper Sec. IV-A): the side of a laptop with a USB-C port, approached horizontally by
# a Panda holding the plug. Smooth, weakly textured surfaces (brushed aluminium, grey stand, pale table).
# World: z up, table top at z = 0, robot base at the origin.
# Layout: the laptop stands on a 24 cm stand in front of the robot, to its left, turned by 60 deg about the
# vertical so that its left side (the ports) faces the robot at an angle: the plug goes in along world heading
# 60 deg (not straight away from the base), at TCP (0.524, 0.130, 0.250) m. The collection sweep then backs off
# obliquely past the base at a comfortable height: the paper's whole spiral is followed (docs/collection.md).
# (Before, the laptop sat 8 cm high, straight ahead with the port facing the base: the sweep backed off
# toward the base at table height, link 6 came to rest on the table and joint 4 reached its limit.)
name: cable_insertion
description: Panda inserts a held USB-C plug into the side port of a laptop (weakly textured)
robot: pybullet_panda

textures:
  table: {kind: noise, color: [196, 190, 178], contrast: 0.06, scale_px: 24, seed: 1}
  riser: {kind: noise, color: [120, 124, 130], contrast: 0.04, scale_px: 32, seed: 2}
  aluminium: {kind: brushed, color: [192, 194, 198], contrast: 0.05, scale_px: 60, seed: 3}
  screen: {kind: noise, color: [30, 32, 38], contrast: 0.08, scale_px: 40, seed: 4}

bodies:
  - {name: table, shape: box, size: [1.6, 1.2, 0.04], position: [0.4, 0.0, -0.02], texture: table}
  # the stand: 14 x 26 cm, its top (z = 0.241) under the laptop's bottom; set back 8 cm from the laptop's port
  # side (3 cm toward the hinge from the laptop's centre), so the laptop overhangs it there: the fingers, which
  # reach below the laptop's bottom at the port, clear it, also after the dynamic setting slides the laptop
  - {name: riser, shape: box, size: [0.14, 0.26, 0.241], position: [0.655, 0.256, 0.1205], rpy_deg: [0, 0, 60],
     texture: riser}
  # the laptop base: 24 cm deep, 34 cm wide, 18 mm thick; its origin is its centre, its left side (the ports)
  # is the face at laptop x = -0.12
  - {name: laptop, shape: box, size: [0.24, 0.34, 0.018], position: [0.64, 0.23, 0.25], rpy_deg: [0, 0, 60],
     texture: aluminium, specular: 0.4}
  - {name: lid, parent: laptop, shape: box, size: [0.008, 0.34, 0.22], position: [0.135, 0.0, 0.112],
     rpy_deg: [0, -12, 0], texture: aluminium, specular: 0.4}
  - {name: screen_face, parent: lid, shape: box, size: [0.001, 0.32, 0.20], position: [-0.0045, 0.0, 0.0],
     texture: screen, collision: false}
  - {name: keyboard, parent: laptop, shape: box, size: [0.11, 0.28, 0.0006], position: [0.02, 0.0, 0.0093],
     color: [0.16, 0.16, 0.18, 1], collision: false}
  - {name: touchpad, parent: laptop, shape: box, size: [0.07, 0.10, 0.0004], position: [-0.085, 0.0, 0.0092],
     color: [0.70, 0.71, 0.74, 1], collision: false}
  # side ports on the face at x = -0.12 (laptop frame): USB-C (target), a second USB-C, an audio jack
  - {name: port, parent: laptop, shape: box, size: [0.0008, 0.0089, 0.0032], position: [-0.1203, 0.05, 0.0],
     color: [0.03, 0.03, 0.03, 1]}
  - {name: port_tongue, parent: port, shape: box, size: [0.0002, 0.0066, 0.0007], position: [-0.00045, 0, 0],
     color: [0.35, 0.33, 0.25, 1], collision: false}
  - {name: port2, parent: laptop, shape: box, size: [0.0008, 0.0089, 0.0032], position: [-0.1203, 0.035, 0.0],
     color: [0.03, 0.03, 0.03, 1]}
  - {name: jack, parent: laptop, shape: cylinder, radius: 0.0018, length: 0.0008, position: [-0.1203, -0.06, 0.0],
     rpy_deg: [0, 90, 0], color: [0.05, 0.05, 0.05, 1]}
  - {name: led, parent: laptop, shape: box, size: [0.0006, 0.002, 0.001], position: [-0.1203, 0.075, 0.0],
     color: [0.9, 0.95, 1.0, 1], collision: false}

# the plug in the gripper, TCP frame: z = plug axis (approach), fingers squeeze along y
held:
  - {name: plug_overmold, shape: box, size: [0.0065, 0.012, 0.022], position: [0, 0, 0.0],
     color: [0.93, 0.93, 0.92, 1]}
  - {name: plug_shell, shape: box, size: [0.0024, 0.0083, 0.0066], position: [0, 0, 0.0143],
     color: [0.75, 0.76, 0.78, 1], specular: 0.6}

# TCP 6 mm in front of the port with the plug axis on the port axis (TCP z = world +x, TCP x = world up);
# plug tip at TCP + 17.6 mm, port opening at laptop x = -0.1207
target: {relative_to: port, position: [-0.0240, 0.0, 0.0], rpy_deg: [180, -90, 0]}
look_at: {relative_to: port}
task:  # insert: 12 mm along the plug axis (tip 6 mm deep); USB-C clearance ~0.1 mm, chamfers forgive ~0.3 mm
  axis_e: [0, 0, 1]
  length_mm: 12.0
  lateral_tol_mm: 0.3
  angle_tol_deg: 1.5
  speed_mm_s: 20.0
target_object: [laptop, keyboard, touchpad, port, port_tongue, port2, jack, led]

occluders:  # sheets lying on the laptop's front edge (visual only): 25% / 50% of its pixels in the reference view
  occlusion_25:
    - {name: sheet_25, parent: laptop, shape: box, size: [0.04, 0.34, 0.001], position: [-0.095, 0.0, 0.0100],
       color: [0.95, 0.95, 0.93, 1], collision: false}
  occlusion_50:
    - {name: sheet_50, parent: laptop, shape: box, size: [0.112, 0.34, 0.001], position: [-0.059, 0.0, 0.0100],
       color: [0.95, 0.95, 0.93, 1], collision: false}

dynamic:  # the laptop slides on its stand by 3-5 cm and turns by up to 5 deg after the reference capture
  body: laptop
  translation_mm: [30.0, 50.0]
  direction_deg: [0.0, 360.0]
  yaw_deg: 5.0
  nominal_mm: [0.0, 40.0]
