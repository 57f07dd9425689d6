# A reduced-budget run of the paper's basic quartet (B1.1, B2.1, B3.1, B4.1): a battery that
# lasts 6 s of a 20 s evaluation, so the organiser must learn to charge. Seconds to a minute.
name: demo
seed: 7
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
  degree: 2
evaluation:
  copies: 3
  steps: 1000
  dt_s: 0.02
  battery_life_s: 6.0
  fitness_measure: sum
ga:
  population_size: 50
  generations: 100
