(define (domain d)
  (:requirements :strips :adl)
  (:predicates (p)))
