# Connector panel (the second unseen scene of issue 34, YAML only): a Panda holds an RJ45 plug above one port of a
# network switch lying on the bench, ports up. No stand-in was trained on it. A dark grey metal switch with a row of
# eight RJ45 ports (dark openings with gold contacts), port labels, link LEDs and screws; a patch cable and a
# second box on a pale bench mat. World: z up, table top at z = 0, robot base at the origin.
name: connector_panel
description: Panda inserts a held RJ45 plug into a port of a network switch (never trained on)
robot: pybullet_panda

textures:
  table: {kind: noise, color: [150, 146, 136], contrast: 0.07, scale_px: 18, seed: 41}
  housing: {kind: brushed, color: [72, 75, 80], contrast: 0.18, scale_px: 5, seed: 42}
  faceplate: {kind: noise, color: [46, 48, 52], contrast: 0.10, scale_px: 6, seed: 43}
  box: {kind: checker, color: [205, 200, 188], color2: [176, 170, 160], scale_px: 24, seed: 44}

bodies:
  - {name: table, shape: box, size: [1.6, 1.2, 0.04], position: [0.4, 0.0, -0.02], texture: table}
  # the switch: 30 cm long (along world y), 9 cm deep, 3 cm high; its top face (z = 0.015 in its frame) holds the ports
  - {name: switch, shape: box, size: [0.09, 0.30, 0.03], position: [0.55, 0.0, 0.015], texture: housing}
  - {name: port_strip, parent: switch, shape: box, size: [0.026, 0.24, 0.0004], position: [0.0, 0.0, 0.0152],
     texture: faceplate, collision: false}
  # eight RJ45 openings, 2.6 cm apart along the strip; the target is port_3 (the fourth from -y)
  - {name: port_0, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, -0.091, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_1, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, -0.065, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_2, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, -0.039, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_3, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, -0.013, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_4, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, 0.013, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_5, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, 0.039, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_6, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, 0.065, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  - {name: port_7, parent: port_strip, shape: box, size: [0.0140, 0.0117, 0.0002], position: [0.0, 0.091, 0.0003],
     color: [0.02, 0.02, 0.02, 1], collision: false}
  # the target port's contacts and latch notch: the detail the last millimetre is read from
  - {name: contacts_3, parent: port_3, shape: box, size: [0.0030, 0.0090, 0.0001], position: [0.0035, 0.0, 0.0001],
     color: [0.80, 0.65, 0.25, 1], collision: false}
  - {name: latch_3, parent: port_3, shape: box, size: [0.0030, 0.0060, 0.0001], position: [-0.0055, 0.0, 0.0001],
     color: [0.12, 0.12, 0.13, 1], collision: false}
  - {name: contacts_5, parent: port_5, shape: box, size: [0.0030, 0.0090, 0.0001], position: [0.0035, 0.0, 0.0001],
     color: [0.80, 0.65, 0.25, 1], collision: false}
  # link LEDs beside ports 1, 3 and 6, a label strip along the ports and a brand plate
  - {name: led_1, parent: switch, shape: box, size: [0.003, 0.002, 0.0004], position: [0.018, -0.065, 0.0152],
     color: [0.20, 0.90, 0.30, 1], collision: false}
  - {name: led_3, parent: switch, shape: box, size: [0.003, 0.002, 0.0004], position: [0.018, -0.013, 0.0152],
     color: [0.95, 0.65, 0.10, 1], collision: false}
  - {name: led_6, parent: switch, shape: box, size: [0.003, 0.002, 0.0004], position: [0.018, 0.065, 0.0152],
     color: [0.20, 0.90, 0.30, 1], collision: false}
  - {name: labels, parent: switch, shape: box, size: [0.006, 0.22, 0.0003], position: [-0.020, 0.0, 0.0152],
     color: [0.92, 0.92, 0.88, 1], collision: false}
  - {name: brand, parent: switch, shape: box, size: [0.020, 0.035, 0.0003], position: [0.0, 0.128, 0.0152],
     color: [0.15, 0.35, 0.75, 1], collision: false}
  # a patch cable on the bench and a second box behind the switch
  - {name: cable_a, shape: cylinder, radius: 0.003, length: 0.22, position: [0.47, -0.06, 0.003],
     rpy_deg: [0, 90, 20], color: [0.20, 0.45, 0.85, 1]}
  - {name: cable_b, shape: cylinder, radius: 0.003, length: 0.16, position: [0.45, 0.09, 0.003],
     rpy_deg: [0, 90, -35], color: [0.85, 0.80, 0.20, 1]}
  - {name: box, shape: box, size: [0.08, 0.12, 0.05], position: [0.69, -0.10, 0.025], texture: box}

scatter:
  - name: screw
    parent: switch
    count: 10
    top_z: 0.015
    region: [[-0.042, -0.145], [0.042, 0.145]]
    keepout:  # the port strip and the label strip
      - [-0.024, -0.125, 0.016, 0.125]
    size_min: [0.003, 0.003, 0.0005]
    size_max: [0.005, 0.005, 0.0015]
    cylinder_fraction: 0.9
    colors: [[0.7, 0.7, 0.72, 1], [0.25, 0.25, 0.27, 1]]
    seed: 45

# the RJ45 plug in the gripper, TCP frame: its boot between the fingers, the clear plug body below it along the
# TCP z axis, its tip 39 mm below the TCP
held:
  - {name: boot, shape: box, size: [0.010, 0.009, 0.024], position: [0.0, 0.0, 0.006], color: [0.30, 0.55, 0.90, 1]}
  - {name: plug, shape: box, size: [0.0135, 0.0115, 0.021], position: [0.0, 0.0, 0.0285],
     color: [0.82, 0.84, 0.86, 1], specular: 0.3}
  - {name: plug_pins, shape: box, size: [0.0020, 0.0085, 0.004], position: [0.0045, 0.0, 0.036],
     color: [0.80, 0.65, 0.25, 1]}

# TCP 59 mm above port_3 (the plug's tip 20 mm above it), pointing down, the latch side toward -x
target: {relative_to: port_3, position: [0.0, 0.0, 0.059], rpy_deg: [180, 0, 0]}
look_at: {relative_to: port_3}
task:  # push 30 mm down: the tip enters 10 mm; an RJ45 port leaves about 0.3 mm
  axis_e: [0, 0, 1]
  length_mm: 30.0
  lateral_tol_mm: 0.3
  angle_tol_deg: 1.0
  speed_mm_s: 20.0
target_object: [switch, port_strip, port_3, contacts_3, latch_3]
