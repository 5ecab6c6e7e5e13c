; sort of 3 objects (seed 0): 3 literals, minimal plan 3 steps.
; written by: tamp problems --family sort --domain shelf --objects 3 --seed 0
; @scene ../scenes/sort3_s0.yaml
(define (problem sort3_s0) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (on block_0 shelf_board_0)
    (on block_1 shelf_board_0)
    (on block_2 shelf_board_0))))
