# The paper's basic run: quartet B1.1/B2.1/B3.1/B4.1 with the Table I settings
# (N = 100, G = 500, N_e = 5, T = 2000, dt = 20 ms).
name: paper-basic
seed: 1
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
  degree: 2
evaluation:
  copies: 5
  steps: 2000
  dt_s: 0.02
  battery_life_s: 20.0
  fitness_measure: sum
ga:
  population_size: 100
  generations: 500
