# tower of 3 objects, seed 0 (tamp problems); goal and plan length in ../problems/tower3_s0.pddl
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
  size: [0.056, 0.056, 0.056]
  'on': table
  at: [0.865, -0.032]
- name: block_1
  size: [0.052, 0.052, 0.052]
  'on': table
  at: [0.829, 0.184]
- name: block_2
  size: [0.051, 0.051, 0.051]
  'on': table
  at: [0.849, -0.198]
