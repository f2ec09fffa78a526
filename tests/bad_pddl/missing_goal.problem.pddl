(define (problem q)
  (:domain blocksworld-original)
  (:objects a b)
  (:init (arm-empty)))
