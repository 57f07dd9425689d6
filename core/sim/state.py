"""Column layout of the per-robot state array shared by the compiled kernels.

One row per robot, float64: pose, body speeds, the PI integral states and the battery.
"""

X = 0  # m
Y = 1  # m
HEADING = 2  # rad, counter-clockwise from the x axis
SPEED = 3  # m/s, curvilinear speed v of eq. (1)
TURN_RATE = 4  # rad/s, rotational speed of eq. (2)
INTEGRAL_LEFT = 5  # rad, I_L of eq. (5)
INTEGRAL_RIGHT = 6  # rad, I_R of eq. (5)
BATTERY = 7  # normalised energy E in [0, 1]
N_COLUMNS = 8
