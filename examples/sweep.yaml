# A sweep: 2 fields x 2 values x 3 seeds = 12 small experiments from one file, about a minute
# on two cores (umevo sweep examples/sweep.yaml). The base spec is the demo's reduced model
# (first edition: charging while moving, task credit = path; see demo.yaml) at a smaller
# budget; the sweep section says what varies. Every other field is the base spec's.
name: sigma-degree
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
evaluation:
  copies: 3
  steps: 1000
  battery_life_s: 6.0
  charging: while_moving
  task_credit: path
behaviour:
  grazing_bias_max: 0.05     # the first edition's moving obstacles
ga:
  population_size: 24
  generations: 30
  mutation: gaussian         # mutation_sigma is the width of its steps
sweep:
  grid:                      # every combination of these values ...
    ga.mutation_sigma: [0.05, 0.2]
    organiser.degree: [1, 2]
  seeds: [1, 2, 3]           # ... times every seed
