# Four blocks: block_1 stacked on block_0, two loose ones.
domain: table
camera: {seed: 1}
fixtures:
  - {name: table, kind: table, position: [0.65, 0.0], size: [0.9, 0.7, 0.55], yaw: 0.3}
objects:
  - {name: block_0, size: [0.07, 0.07, 0.06], on: table, at: [0.62, -0.12]}
  - {name: block_1, size: [0.05, 0.05, 0.05], on: block_0}
  - {name: block_2, size: [0.05, 0.06, 0.07], on: table, at: [0.60, 0.15], yaw: 0.5}
  - {name: block_3, size: [0.06, 0.05, 0.05], on: table, at: [0.92, 0.08]}
