# Four blocks on a two-board shelf.
domain: shelf
camera: {seed: 2}
fixtures:
  - {kind: shelf, position: [0.72, 0.05], yaw: 2.95, width: 0.8, depth: 0.33, boards: [0.10, 0.46]}
objects:
  - {name: block_0, size: [0.05, 0.05, 0.07], on: shelf_board_0, offset: [-0.02, -0.22]}
  - {name: block_1, size: [0.06, 0.06, 0.06], on: shelf_board_0, offset: [0.03, 0.05]}
  - {name: block_2, size: [0.05, 0.05, 0.06], on: shelf_board_1, offset: [0.0, -0.15]}
  - {name: block_3, size: [0.06, 0.05, 0.08], on: shelf_board_1, offset: [0.02, 0.2]}
