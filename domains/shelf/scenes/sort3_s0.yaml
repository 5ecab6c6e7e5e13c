# sort of 3 objects, seed 0 (tamp problems); goal and plan length in ../problems/sort3_s0.pddl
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
  size: [0.059, 0.059, 0.059]
  'on': shelf_board_1
  offset: [0.0, 0.0]
- name: block_1
  size: [0.048, 0.048, 0.048]
  'on': shelf_board_1
  offset: [0.0, -0.22]
- name: block_2
  size: [0.06, 0.06, 0.06]
  'on': shelf_board_1
  offset: [0.0, -0.11]
