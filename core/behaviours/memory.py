"""Columns of the small per-robot memory that stateful behaviours keep between steps."""

PHASE_END_S = 0  # B1.2: clock time at which the current run or turn ends
TURN_DIRECTION = 1  # B1.2: 0 while running, +1 / -1 while turning counter-/clockwise
GRAZING_BIAS = 2  # B2.3: current curvature bias of the grazing path
DRAWS = 3  # draws taken so far from the robot's random stream
WALK_CLOCK_S = 4  # B1.2 with a cumulative clock: time spent in B1.2 so far, s
N_COLUMNS = 5
