; 1 step: stack block_0 on block_2.
; @scene ../scenes/three_blocks.yaml
(define (problem stack) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (on block_0 block_2)))
