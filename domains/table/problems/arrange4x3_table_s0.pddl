; arrange of 4 objects (seed 0): 20 literals, made by 3 random steps (a plan needs at most as many).
; written by: tamp problems --family arrange --domain table --objects 4 --seed 0 --steps 3
; @scene ../scenes/arrange4x3_table_s0.yaml
(define (problem arrange4x3_table_s0) (:domain table)
  (:objects block_0 block_1 block_2 block_3 - movable table - fixture)
  (:init)  ; perceived from the scene, not written
  (:goal (and
    (not (left block_0 block_3))
    (left block_2 block_1)
    (not (behind block_2 block_1))
    (behind block_3 block_0)
    (boundary block_2 table)
    (not (left table block_0))
    (not (left table block_1))
    (not (left table block_2))
    (not (left block_0 table))
    (not (left block_0 block_1))
    (not (left block_2 block_3))
    (not (behind block_1 block_2))
    (not (above table block_2))
    (not (above block_1 block_0))
    (not (contact block_0 block_1))
    (not (boundary table block_1))
    (not (boundary table block_2))
    (not (boundary block_1 block_2))
    (not (boundary block_1 block_3))
    (not (boundary block_2 block_3)))))
