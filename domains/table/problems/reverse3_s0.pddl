; reverse of 3 objects (seed 0): 2 literals, minimal plan 3 steps.
; written by: tamp problems --family reverse --domain table --objects 3 --seed 0
; @scene ../scenes/reverse3_s0.yaml
(define (problem reverse3_s0) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (on block_0 block_1)
    (on block_1 block_2))))
