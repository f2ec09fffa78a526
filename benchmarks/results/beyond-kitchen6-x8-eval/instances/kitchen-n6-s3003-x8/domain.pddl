; kinotamp's Kitchen: a robot moves foods between the table, a sink and a stove.
; A food is cleaned only while it stands on the sink, and cooked only on the stove once cleaned.
; Names (domain, actions, predicates, constants) follow the paper's domain_kitchen.pddl
; (Kwon & Kim, after PDDLStream's kitchen) so that the paper's problem files run unchanged.
; `flow-ok` makes a put-down on the sink or the stove be followed at once by the clean or cook.
(define (domain kitchen)
  (:requirements :strips :typing :equality :negative-preconditions)
  (:types
    phys - object                 ; a surface something can stand on
    sink stove table - phys)
  (:constants
    mytable - table
    mysink - sink
    mystove - stove
    radish egg bacon chicken celery apple - object)
  (:predicates
    (hand-empty)
    (flow-ok)
    (holding ?obj - object)
    (on ?obj - object ?on - phys)
    (must-clean ?obj - object)
    (must-cook ?obj - object)
    (cleaned ?obj - object)
    (cooked ?obj - object))

  (:action pickup
    :parameters (?obj - object ?on - phys)
    :precondition (and (on ?obj ?on) (hand-empty) (flow-ok))
    :effect (and (holding ?obj) (not (on ?obj ?on)) (not (hand-empty))))

  (:action putdown_table
    :parameters (?obj - object ?t - table)
    :precondition (and (holding ?obj) (flow-ok))
    :effect (and (on ?obj ?t) (hand-empty) (not (holding ?obj))))

  (:action putdown_sink
    :parameters (?obj - object ?s - sink)
    :precondition (and (holding ?obj) (flow-ok))
    :effect (and (on ?obj ?s) (hand-empty) (must-clean ?obj)
                 (not (holding ?obj)) (not (flow-ok))))

  (:action putdown_stove
    :parameters (?obj - object ?st - stove)
    :precondition (and (holding ?obj) (flow-ok))
    :effect (and (on ?obj ?st) (hand-empty) (must-cook ?obj)
                 (not (holding ?obj)) (not (flow-ok))))

  (:action clean
    :parameters (?obj - object ?s - sink)
    :precondition (and (on ?obj ?s) (must-clean ?obj))
    :effect (and (cleaned ?obj) (flow-ok) (not (must-clean ?obj))))

  (:action cook
    :parameters (?obj - object ?st - stove)
    :precondition (and (on ?obj ?st) (cleaned ?obj) (must-cook ?obj))
    :effect (and (cooked ?obj) (flow-ok)
                 (not (cleaned ?obj)) (not (must-cook ?obj)))))
