# The basic quartet searched by CMA-ES instead of the paper's GA (search.algorithm: cma-es):
# Table I's sizes (population 100, 500 generations, 5 copies of 2000 steps) and the
# study's normalised state variables. The quartet's 282 genes are above 100, so
# covariance 'auto' runs sep-CMA (docs/MODEL.md, "Second search: CMA-ES").
# ga.population_size, ga.generations and ga.fitness_threshold apply to either search.
name: cma-basic
seed: 1
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
  variable_scaling: normalised
evaluation:
  copies: 5
  steps: 2000
ga:
  population_size: 100
  generations: 500
search:
  algorithm: cma-es
  cma:
    sigma0: 0.5
    bound: 20.0
    covariance: auto
