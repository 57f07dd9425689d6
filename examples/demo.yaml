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
ga:
  population_size: 50
  generations: 100
