# A reduced-budget run of the paper's basic quartet (B1.1, B2.1, B3.1, B4.1): a battery that
# lasts 6 s of a 20 s evaluation, so the organiser must learn to charge. About half a minute
# on two idle cores; 16-18 s of CPU over all its processes, 35-50 s wall when measured on a
# 2-core machine shared with other work (the same as the old seed 7 under the same load).
#
# Why seed 14. At this budget most seeds end in a local optimum that never charges: every copy
# of the best organiser runs its battery empty at 6 s or hits something first. The best
# organiser's copies, replayed in the environment of the generation that found it (what
# `umevo demo` prints), for seeds 6-20 (copies that survived the 20 s, fitness in m):
#   6: 0/3, 4.04   7: 0/3, 3.26   8: 0/3, 2.92   9: 0/3, 3.90  10: 2/3, 2.51
#  11: 3/3, 6.13  12: 3/3, 3.13  13: 0/3, 5.13  14: 3/3, 5.07  15: 0/3, 3.91
#  16: 2/3, 2.68  17: 3/3, 4.83  18: 3/3, 3.06  19: 3/3, 7.19  20: 0/3, 3.13
# A bigger budget did not fix a bad seed: seed 7 (the old demo seed) with 200 generations,
# population 100, or both still found no survivor, and 300 generations of 30 found one that
# survives by barely moving (1.05 m a copy); 200 generations left seeds 6, 8, 9 and 13 without
# one; a 10 s battery did not help either. Seed 14 survives in all 3 copies (1.6-1.75 m each)
# with the last generation's best, and it holds up best in environments evolution never saw:
# 36 of 60 copies survived in 20 such environments (seed 19: 17 of 60, seed 11: 22 of 60).
# Those environments were generation seeds 1000-1019 of the run's own seed; the demo seed is
# none of the study's (runs 1-5, validation and random baseline 2004, baseline sweep 999), so
# choosing it used no environment the study reports on.
#
# The demo runs the FIRST EDITION's model (charging while moving, task credit = path, the
# moving obstacles' path of 10 cm radius; the
# quartet has no B1.2), so that the table above still holds. With the second edition's model
# (docs/MODEL.md, "Second-edition model": charging only at rest, task distance from the task
# behaviour's own motion) no seed of 6-20 finds an organiser that charges at this budget:
#   6: 0/3, 3.26   7: 0/3, 2.56   8: 0/3, 3.00   9: 0/3, 3.84  10: 0/3, 2.49
#  11: 0/3, 2.93  12: 0/3, 1.68  13: 0/3, 2.54  14: 0/3, 4.10  15: 0/3, 4.59
#  16: 0/3, 2.92  17: 0/3, 2.94  18: 0/3, 2.94  19: 0/3, 2.63  20: 0/3, 4.30
# and 250 generations left seeds 11, 17 and 19 at 0/3 (no better than at 100) and seed 14 at
# 1/3 (6.22): the flickering that charged while moving no longer pays, and the first
# edition's search (issue 12, items 1-3) rarely finds an organiser that stops long enough.
# The new search options alone (ga.mutation: gaussian, organiser.rate_encoding: log,
# variable_scaling: normalised, their defaults otherwise) raise the fitness but still end
# 0/3 for seeds 6, 7, 8, 11, 14, 19 (3.95-5.56).
# Once the second edition's search settings land, drop the two first-edition fields below
# and pick the seed again from 6-20 as above.
name: demo
seed: 14
organiser:
  behaviours: [B1.1, B2.1, B3.1, B4.1]
  degree: 2
evaluation:
  copies: 3
  steps: 1000
  dt_s: 0.02
  battery_life_s: 6.0
  fitness_measure: sum
  charging: while_moving     # first edition, see above
  task_credit: path          # first edition, see above
ga:
  population_size: 50
  generations: 100
behaviour:
  grazing_bias_max: 0.05     # the first and second editions' moving obstacles, see above
