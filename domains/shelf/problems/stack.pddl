; 1 step: block_1 on block_0.
; @scene ../scenes/two_boards.yaml
(define (problem stack) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (on block_1 block_0)))
