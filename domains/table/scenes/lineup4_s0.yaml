# lineup of 4 objects, seed 0 (tamp problems); goal and plan length in ../problems/lineup4_s0.pddl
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
  size: [0.052, 0.052, 0.052]
  'on': table
  at: [0.667, 0.01]
- name: block_1
  size: [0.053, 0.053, 0.053]
  'on': table
  at: [0.443, 0.151]
- name: block_2
  size: [0.05, 0.05, 0.05]
  'on': table
  at: [0.516, -0.164]
- name: block_3
  size: [0.057, 0.057, 0.057]
  'on': table
  at: [0.831, -0.009]
