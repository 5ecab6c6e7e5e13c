# A table with three blocks in a row, seen from the robot's side (view-frame left = world +y).
domain: table
camera: {seed: 0}
fixtures:
  - {name: table, kind: table, position: [0.65, 0.0], size: [0.8, 0.6, 0.6], yaw: 0.0}
objects:
  - {name: block_0, size: [0.05, 0.05, 0.07], on: table, at: [0.60, -0.15], yaw: 0.2}
  - {name: block_1, size: [0.06, 0.06, 0.05], on: table, at: [0.62, 0.10]}
  - {name: block_2, size: [0.05, 0.07, 0.06], on: table, at: [0.78, -0.02], yaw: -0.4}
