; 2 steps: block_0 on block_1, and block_2 left of block_1.
; @scene ../scenes/three_blocks.yaml
(define (problem stack_and_left) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and (on block_0 block_1)
              (left block_2 block_1))))
