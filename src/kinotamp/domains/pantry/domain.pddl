; kinotamp's Pantry: groceries in a cabinet's drawer go onto a tray, groceries on the table go into
; the drawer, and the drawer ends closed. Only an open drawer can be reached into; opening and
; closing it need an empty hand.
(define (domain pantry)
  (:requirements :strips :typing :negative-preconditions)
  (:types item drawer tray)
  (:predicates
    (in ?i - item ?d - drawer)
    (on ?i - item ?t - tray)
    (on-table ?i - item)
    (holding ?i - item)
    (hand-empty)
    (open ?d - drawer)
    (closed ?d - drawer))

  (:action open-drawer
    :parameters (?d - drawer)
    :precondition (and (hand-empty) (closed ?d))
    :effect (and (open ?d) (not (closed ?d))))

  (:action close-drawer
    :parameters (?d - drawer)
    :precondition (and (hand-empty) (open ?d))
    :effect (and (closed ?d) (not (open ?d))))

  (:action take
    :parameters (?i - item ?d - drawer)
    :precondition (and (in ?i ?d) (open ?d) (hand-empty))
    :effect (and (holding ?i) (not (in ?i ?d)) (not (hand-empty))))

  (:action stow
    :parameters (?i - item ?d - drawer)
    :precondition (and (holding ?i) (open ?d))
    :effect (and (in ?i ?d) (hand-empty) (not (holding ?i))))

  (:action pick
    :parameters (?i - item)
    :precondition (and (on-table ?i) (hand-empty))
    :effect (and (holding ?i) (not (on-table ?i)) (not (hand-empty))))

  (:action put
    :parameters (?i - item ?t - tray)
    :precondition (holding ?i)
    :effect (and (on ?i ?t) (hand-empty) (not (holding ?i)))))
