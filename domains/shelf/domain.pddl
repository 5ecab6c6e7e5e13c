; The shelf domain: the learned relations are the predicates, the skills are the actions.
; Effects are learned (latent dynamics), so the actions declare empty ones (the file stays portable PDDL).
; `on` is derived from the learned predicates: resting on top of, in contact.
; Preconditions are read with the learned predicates too: a push slides one object, never one of a stack.
; @checkpoint erdt-shelf
(define (domain shelf)
  (:requirements :strips :typing :negative-preconditions :universal-preconditions :derived-predicates)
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
    (movable ?a - segment)
    (on ?a - segment ?b - segment))
  (:derived (on ?a - segment ?b - segment) (and (above ?a ?b) (contact ?a ?b)))
  (:action push :parameters (?o - movable)
    :precondition (forall (?x - movable) (and (not (on ?o ?x)) (not (on ?x ?o))))
    :effect (and))
  (:action pick_place :parameters (?o - movable) :precondition (and) :effect (and)))
