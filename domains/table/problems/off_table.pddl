; 1 step, object-environment: block_3 off the table.
; @scene ../scenes/stack_four.yaml
(define (problem off_table) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (not (above block_3 table))))
