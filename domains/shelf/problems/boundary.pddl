; 1 step, object-environment: block_2 at the top board's boundary.
; @scene ../scenes/two_boards.yaml
(define (problem boundary) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (boundary block_2 shelf_board_1)))
