; lineup of 3 objects (seed 0): 2 literals, minimal plan 2 steps.
; written by: tamp problems --family lineup --domain table --objects 3 --seed 0
; @scene ../scenes/lineup3_s0.yaml
(define (problem lineup3_s0) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (left block_2 block_1)
    (left block_1 block_0))))
