; 1 step, object-environment: block_0 onto the top board.
; @scene ../scenes/two_boards.yaml
(define (problem to_top_board) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (contact block_0 shelf_board_1)))
