; kinotamp's Blocksworld: the IPC four-operator domain, one arm.
; Action and predicate names, and the domain name, follow the paper's domain_blocksworld_pr.pddl
; (Kwon & Kim) so that the paper's problem files run against this domain unchanged.
(define (domain blocksworld-original)
  (:requirements :strips)
  (:predicates
    (clear ?x)        ; nothing stands on ?x
    (on-table ?x)     ; ?x stands directly on the table
    (arm-empty)       ; the arm holds nothing
    (holding ?x)      ; the arm holds ?x
    (on ?x ?y))       ; ?x stands directly on ?y

  (:action pickup
    :parameters (?ob)
    :precondition (and (clear ?ob) (on-table ?ob) (arm-empty))
    :effect (and (holding ?ob)
                 (not (clear ?ob)) (not (on-table ?ob)) (not (arm-empty))))

  (:action putdown
    :parameters (?ob)
    :precondition (holding ?ob)
    :effect (and (clear ?ob) (on-table ?ob) (arm-empty)
                 (not (holding ?ob))))

  (:action stack
    :parameters (?ob ?underob)
    :precondition (and (holding ?ob) (clear ?underob))
    :effect (and (arm-empty) (clear ?ob) (on ?ob ?underob)
                 (not (holding ?ob)) (not (clear ?underob))))

  (:action unstack
    :parameters (?ob ?underob)
    :precondition (and (on ?ob ?underob) (clear ?ob) (arm-empty))
    :effect (and (holding ?ob) (clear ?underob)
                 (not (on ?ob ?underob)) (not (clear ?ob)) (not (arm-empty)))))
