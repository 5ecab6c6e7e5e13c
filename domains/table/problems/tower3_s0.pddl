; tower of 3 objects (seed 0): 4 literals, minimal plan 2 steps.
; written by: tamp problems --family tower --domain table --objects 3 --seed 0
; @scene ../scenes/tower3_s0.yaml
(define (problem tower3_s0) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:goal (and
    (above block_1 block_0)
    (contact block_1 block_0)
    (above block_2 block_1)
    (contact block_2 block_1))))
