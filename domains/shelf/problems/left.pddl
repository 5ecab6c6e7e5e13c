; 1 step: block_1 left of block_0.
; @scene ../scenes/two_boards.yaml
(define (problem left) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (left block_1 block_0)))
