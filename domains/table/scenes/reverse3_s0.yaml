# reverse of 3 objects, seed 0 (tamp problems); goal and plan length in ../problems/reverse3_s0.pddl
domain: table
camera: {seed: 0}
fixtures:
- name: table
  kind: table
  position: [0.65, 0.0]
  size: [0.8, 0.6, 0.6]
  yaw: 0.0
objects:
- name: block_0
  size: [0.057, 0.057, 0.057]
  'on': table
  at: [0.597, 0.13]
- name: block_1
  size: [0.046, 0.046, 0.046]
  'on': block_0
- name: block_2
  size: [0.055, 0.055, 0.055]
  'on': block_1
