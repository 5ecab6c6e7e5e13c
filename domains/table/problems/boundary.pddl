; 1 step, object-environment: block_1 at the table's boundary (within 10 cm of an edge).
; @scene ../scenes/three_blocks.yaml
(define (problem boundary) (:domain table)
  (:objects block_0 block_1 block_2 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (boundary block_1 table)))
