; 1 step, negated: block_1 no longer on block_0.
; @scene ../scenes/stack_four.yaml
(define (problem unstack) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (not (above block_1 block_0))))
