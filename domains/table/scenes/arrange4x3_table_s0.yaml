# arrange of 4 objects, seed 0 (tamp problems); goal and plan length in ../problems/arrange4x3_table_s0.pddl
family:
  domain: table
  seed: 3000
  episode: 0
  attempt: 0
  objects: [4, 4]
