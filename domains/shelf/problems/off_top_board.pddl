; 1 step, negated: block_2 off the top board.
; @scene ../scenes/two_boards.yaml
(define (problem off_top_board) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (not (contact block_2 shelf_board_1))))
