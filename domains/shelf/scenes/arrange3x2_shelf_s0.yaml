# arrange of 3 objects, seed 0 (tamp problems); goal and plan length in ../problems/arrange3x2_shelf_s0.pddl
family:
  domain: shelf
  seed: 2000
  episode: 0
  attempt: 0
  objects: [3, 3]
