; swap of 4 objects (seed 0): 4 literals, minimal plan 4 steps.
; written by: tamp problems --family swap --domain shelf --objects 4 --seed 0
; @scene ../scenes/swap4_s0.yaml
(define (problem swap4_s0) (:domain shelf)
  (:objects block_0 block_1 block_2 block_3 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (on block_0 shelf_board_1)
    (on block_1 shelf_board_1)
    (on block_2 shelf_board_0)
    (on block_3 shelf_board_0))))
