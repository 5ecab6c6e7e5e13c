; 1 step: put block_0 left of block_1 (left/right in the camera's view).
; @scene ../scenes/three_blocks.yaml
(define (problem left) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (left block_0 block_1)))
