# The README's tutorial scene: two blocks and a duck on a table, seen from the robot's side.
# Positions are world x (away from the robot), y (to the robot's left) in metres; sizes in metres.
domain: table
camera: {seed: 0}
fixtures:
  - {name: table, kind: table, position: [0.65, 0.0], size: [0.8, 0.6, 0.6]}
objects:
  - {name: red_block, size: [0.05, 0.05, 0.05], on: table, at: [0.58, -0.14], color: [0.8, 0.2, 0.2]}
  - {name: blue_block, size: [0.06, 0.06, 0.06], on: table, at: [0.70, 0.02], color: [0.2, 0.3, 0.8]}
  - {name: duck, mesh: duck_vhacd.urdf, size: 0.08, on: table, at: [0.55, 0.16]}
