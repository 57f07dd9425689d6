# Run basic/I/seed-1 of `umevo study paper --budget full` (edition 3): its spec, every
# field, exactly as the study submits it: the budget's population, generations, copies and
# steps, and the search options its tuning study chose (recorded in
# docs/results/full/data.json). Made by `umevo study spec basic/I/seed-1`; `umevo run` this
# file to evolve that run bit for bit.
name: study-full/basic/I/seed-1
seed: 1
organiser:
  behaviours:
  - B1.1
  - B2.1
  - B3.1
  - B4.1
  zero_utility: B3.1
  degree: 2
  rate_encoding: linear
  variable_scaling: normalised
evaluation:
  copies: 5
  steps: 2000
  dt_s: 0.02
  battery_life_s: 20.0
  fitness_measure: sum
  moving_obstacles: null
  charging: at_rest_no_drain
  task_credit: own_motion_carried
  kernel: 2
ga:
  population_size: 100
  generations: 500
  tournament_size: 2
  tournament_probability: 0.75
  crossover_probability: 0.7
  mutation_rate: 0.02
  creep_probability: 0.8
  creep_size: 0.2
  mutation: gaussian
  mutation_sigma: 0.1
  init_range: 1.0
  abstract_init_range: null
  initial_chromosomes: []
  elitism: 1
  fitness_threshold: null
behaviour:
  wander_speed: 0.3
  drunkard_run_min_s: 0.5
  drunkard_run_max_s: 2.0
  drunkard_clock: cumulative
  turn_speed: 0.3
  avoid_threshold: 0.05
  recede_threshold: 0.3
  grazing_speed: 0.1
  grazing_bias_max: 0.004
  grazing_bias_change_probability: 0.02
  grazing_threshold: 0.02
  grazing_forward: 0.05
  grazing_turn: 0.35
  charge_exponential_rate_per_s: 0.5
  charge_linear_rate_per_s: 0.25
  charge_delay_steps: 10
  scout_speed: 0.3
  seek_c1_rad_s: 2.0
  seek_c2_rad_s: 1.0
arena: null
