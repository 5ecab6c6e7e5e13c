; 3 steps: block_3 on block_2, block_1 at the boundary, block_0 left of block_2.
; @scene ../scenes/stack_four.yaml
(define (problem three_goals) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and (on block_3 block_2)
              (boundary block_1 table)
              (left block_0 block_2))))
