; lineup of 4 objects (seed 0): 3 literals, minimal plan 3 steps.
; written by: tamp problems --family lineup --domain table --objects 4 --seed 0
; @scene ../scenes/lineup4_s0.yaml
(define (problem lineup4_s0) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (left block_2 block_3)
    (left block_3 block_0)
    (left block_0 block_1))))
