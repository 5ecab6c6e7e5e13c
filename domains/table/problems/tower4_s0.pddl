; tower of 4 objects (seed 0): 3 literals, minimal plan 3 steps.
; written by: tamp problems --family tower --domain table --objects 4 --seed 0
; @scene ../scenes/tower4_s0.yaml
(define (problem tower4_s0) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (on block_1 block_0)
    (on block_2 block_1)
    (on block_3 block_2))))
