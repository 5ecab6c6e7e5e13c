# tower of 4 objects, seed 0 (tamp problems); goal and plan length in ../problems/tower4_s0.pddl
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
  size: [0.06, 0.06, 0.06]
  'on': table
  at: [0.586, -0.143]
- name: block_1
  size: [0.057, 0.057, 0.057]
  'on': table
  at: [0.565, 0.148]
- name: block_2
  size: [0.052, 0.052, 0.052]
  'on': table
  at: [0.863, 0.21]
- name: block_3
  size: [0.052, 0.052, 0.052]
  'on': table
  at: [0.705, -0.217]
