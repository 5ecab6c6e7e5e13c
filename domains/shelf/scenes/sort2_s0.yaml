# sort of 2 objects, seed 0 (tamp problems); goal and plan length in ../problems/sort2_s0.pddl
domain: shelf
camera: {seed: 0}
fixtures:
- kind: shelf
  position: [0.75, 0.0]
  yaw: 3.14159
  width: 0.75
  depth: 0.35
  boards: [0.15, 0.5]
objects:
- name: block_0
  size: [0.048, 0.048, 0.048]
  'on': shelf_board_0
  offset: [0.0, 0.0]
- name: block_1
  size: [0.05, 0.05, 0.05]
  'on': shelf_board_0
  offset: [0.0, -0.11]
