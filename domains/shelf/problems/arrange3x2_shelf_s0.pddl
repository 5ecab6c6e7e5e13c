; arrange of 3 objects (seed 0): 20 literals, made by 2 random steps (a plan needs at most as many).
; written by: tamp problems --family arrange --domain shelf --objects 3 --seed 0 --steps 2
; @scene ../scenes/arrange3x2_shelf_s0.yaml
(define (problem arrange3x2_shelf_s0) (:domain shelf)
  (:objects block_0 block_1 block_2 - movable shelf_frame shelf_board_0 shelf_board_1 - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (contact block_0 block_2)
    (not (left shelf_frame block_0))
    (not (left shelf_frame block_1))
    (not (left block_1 shelf_board_0))
    (not (left block_2 shelf_frame))
    (not (behind shelf_board_0 block_0))
    (not (behind shelf_board_0 block_1))
    (not (behind block_0 shelf_board_1))
    (not (behind block_2 block_1))
    (not (above shelf_frame block_0))
    (not (above shelf_board_0 block_2))
    (not (above block_1 block_2))
    (contact shelf_board_1 block_2)
    (not (contact block_0 block_1))
    (not (boundary shelf_frame block_2))
    (not (boundary shelf_board_1 block_1))
    (not (boundary shelf_board_1 block_2))
    (not (boundary block_1 shelf_board_1))
    (not (boundary block_2 shelf_board_0))
    (not (boundary block_2 shelf_board_1)))))
