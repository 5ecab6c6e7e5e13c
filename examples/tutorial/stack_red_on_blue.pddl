; The README's tutorial goal: the red block on the blue one, and the duck to the right of the blue block.
; @scene my_table.yaml
(define (problem stack_red_on_blue) (:domain table)
  (:objects red_block blue_block duck - movable table - fixture)
  (:init)
  (:goal (and (on red_block blue_block)
              (right duck blue_block))))
