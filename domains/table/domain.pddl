; The table domain: the learned relations are the predicates, the skills are the actions.
; Effects are learned (latent dynamics), so the actions declare none.
; @checkpoint erdt-table
(define (domain table)
  (:requirements :strips :typing :negative-preconditions)
  (:types movable fixture - segment)
  (:predicates
    (left ?a - segment ?b - segment)
    (right ?a - segment ?b - segment)
    (behind ?a - segment ?b - segment)
    (in-front ?a - segment ?b - segment)
    (above ?a - segment ?b - segment)
    (below ?a - segment ?b - segment)
    (contact ?a - segment ?b - segment)
    (boundary ?a - segment ?b - segment)
    (movable ?a - segment))
  (:action push :parameters (?o - movable))
  (:action pick_place :parameters (?o - movable)))
