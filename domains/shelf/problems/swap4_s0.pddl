; swap of 4 objects (seed 0): 8 literals, minimal plan 4 steps.
; written by: tamp problems --family swap --domain shelf --objects 4 --seed 0
; @scene ../scenes/swap4_s0.yaml
(define (problem swap4_s0) (:domain shelf)
  (:objects block_0 block_1 block_2 block_3 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:goal (and
    (above block_0 shelf_board_1)
    (contact block_0 shelf_board_1)
    (above block_1 shelf_board_1)
    (contact block_1 shelf_board_1)
    (above block_2 shelf_board_0)
    (contact block_2 shelf_board_0)
    (above block_3 shelf_board_0)
    (contact block_3 shelf_board_0))))
