(define (problem q)
  (:domain kitchen)
  (:init (hand-empty) (on mytable egg))
  (:goal (cooked egg)))
