; kinotamp's Packing (after cuTAMP's Tetris packing): boxes go from the table into a walled tray.
; The PDDL only knows "in the tray": the order and the poses come from refinement, failed
; placements and backtracking.
(define (domain packing)
  (:requirements :strips :typing)
  (:types box tray)
  (:predicates
    (on-table ?b - box)
    (in ?b - box ?t - tray)
    (holding ?b - box)
    (hand-empty))

  (:action pick
    :parameters (?b - box)
    :precondition (and (on-table ?b) (hand-empty))
    :effect (and (holding ?b) (not (on-table ?b)) (not (hand-empty))))

  (:action pack
    :parameters (?b - box ?t - tray)
    :precondition (holding ?b)
    :effect (and (in ?b ?t) (hand-empty) (not (holding ?b)))))
