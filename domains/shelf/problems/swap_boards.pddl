; 2 steps: block_0 up to the top board, block_3 down to the bottom board.
; @scene ../scenes/four_blocks.yaml
(define (problem swap_boards) (:domain shelf)
  (:objects block_0 block_1 block_2 block_3 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:goal (and (contact block_0 shelf_board_1)
              (contact block_3 shelf_board_0))))
