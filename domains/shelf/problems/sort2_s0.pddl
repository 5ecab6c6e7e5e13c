; sort of 2 objects (seed 0): 2 literals, minimal plan 2 steps.
; written by: tamp problems --family sort --domain shelf --objects 2 --seed 0
; @scene ../scenes/sort2_s0.yaml
(define (problem sort2_s0) (:domain shelf)
  (:objects block_0 block_1 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (on block_0 shelf_board_1)
    (on block_1 shelf_board_1))))
