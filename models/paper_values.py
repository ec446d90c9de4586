"""The numbers of the paper's experiment (Sec. V), importable without the numerics.

:mod:`gljmpa.models.paper` builds the problem from them; the command line takes its defaults
from here.
"""

import math

X0 = (0.0, 0.0, math.pi / 8)  # initial state (φ, θ1, θ2)
Y_D = (0.0, 0.6, 0.0)  # desired output (φ, x_e, y_e)
T = 20.0  # horizon [s]
A3 = 0.02  # angular momentum [kg m²/s]
GAMMA = 0.02  # γ of (13)
HARMONICS = 2  # Fourier harmonics per control
NAME = "paper: SRC robot, Sec. V"
