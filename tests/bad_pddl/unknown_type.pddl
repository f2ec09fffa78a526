(define (domain d)
  (:requirements :strips :typing)
  (:types block - object)
  (:predicates (p ?x - blok)))
