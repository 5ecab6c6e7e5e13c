# lineup of 3 objects, seed 0 (tamp problems); goal and plan length in ../problems/lineup3_s0.pddl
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
  size: [0.059, 0.059, 0.059]
  'on': table
  at: [0.652, -0.009]
- name: block_1
  size: [0.051, 0.051, 0.051]
  'on': table
  at: [0.513, -0.034]
- name: block_2
  size: [0.049, 0.049, 0.049]
  'on': table
  at: [0.444, -0.132]
