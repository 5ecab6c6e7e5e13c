; sort of 2 objects (seed 0): 4 literals, minimal plan 2 steps.
; written by: tamp problems --family sort --domain shelf --objects 2 --seed 0
; @scene ../scenes/sort2_s0.yaml
(define (problem sort2_s0) (:domain shelf)
  (:objects block_0 block_1 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:goal (and
    (above block_0 shelf_board_1)
    (contact block_0 shelf_board_1)
    (above block_1 shelf_board_1)
    (contact block_1 shelf_board_1))))
