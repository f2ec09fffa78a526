; kinotamp's Sorting: items (boxes and cylinders) on the table, some stacked on others, go into
; the walled bin of their colour. An item under another must be unstacked first.
(define (domain sorting)
  (:requirements :strips :typing)
  (:types item bin)
  (:predicates
    (on-table ?x - item)
    (on ?x - item ?y - item)
    (clear ?x - item)
    (in ?x - item ?b - bin)
    (holding ?x - item)
    (hand-empty))

  (:action pick
    :parameters (?x - item)
    :precondition (and (on-table ?x) (clear ?x) (hand-empty))
    :effect (and (holding ?x) (not (on-table ?x)) (not (clear ?x)) (not (hand-empty))))

  (:action unstack
    :parameters (?x - item ?y - item)
    :precondition (and (on ?x ?y) (clear ?x) (hand-empty))
    :effect (and (holding ?x) (clear ?y) (not (on ?x ?y)) (not (clear ?x)) (not (hand-empty))))

  (:action drop
    :parameters (?x - item ?b - bin)
    :precondition (holding ?x)
    :effect (and (in ?x ?b) (clear ?x) (hand-empty) (not (holding ?x)))))
