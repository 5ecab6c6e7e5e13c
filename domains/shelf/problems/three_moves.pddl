; 3 steps: block_0 up, block_2 down, block_1 on block_3.
; @scene ../scenes/four_blocks.yaml
(define (problem three_moves) (:domain shelf)
  (:objects block_0 block_1 block_2 block_3 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and (contact block_0 shelf_board_1)
              (contact block_2 shelf_board_0)
              (on block_1 block_3))))
