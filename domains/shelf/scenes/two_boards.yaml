# A two-board shelf opening towards the robot (-x), blocks on both boards.
domain: shelf
camera: {seed: 0}
fixtures:
  - {kind: shelf, position: [0.75, 0.0], yaw: 3.14159, width: 0.75, depth: 0.35, boards: [0.15, 0.50]}
objects:
  - {name: block_0, size: [0.05, 0.05, 0.08], on: shelf_board_0, offset: [0.0, -0.2]}
  - {name: block_1, size: [0.06, 0.05, 0.06], on: shelf_board_0, offset: [0.02, 0.15], yaw: 0.3}
  - {name: block_2, size: [0.05, 0.06, 0.07], on: shelf_board_1, offset: [0.0, 0.05]}
