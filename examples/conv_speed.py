"""Fig. 'conv_speed': economic growth, J_av - l* of LDE-MPC and undiscounted MPC, log-log slope.

Run: python examples/conv_speed.py [N_MAX]   (default 10000)
"""

import math
import sys

import numpy as np

from finite_empc import solve
from finite_empc.mpc import closed_loop
from finite_empc.models import GROWTH_STEADY_STATE, economic_growth

N_max = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
system = economic_growth()
lstar = -math.log(5 * GROWTH_STEADY_STATE**0.34 - GROWTH_STEADY_STATE)   # the steady state is a grid point
x0 = system.locate([1.0])
lin, und = solve(system, N_max, "linear"), solve(system, 15, "undiscounted")
Ns = sorted({int(round(n)) for n in np.geomspace(1, N_max, 25)})
excess = []
for N in Ns:
    e = closed_loop(system, x0, horizon=N, discount="linear", steps=400, solution=lin, l_star=lstar)
    excess.append(float(e.excess_average_cost))
    print(f"LDE-MPC       N = {N:6d}: J_av - l* = {excess[-1]:.3e}")
for N in range(1, 16):
    e = closed_loop(system, x0, horizon=N, discount="undiscounted", steps=400, solution=und, l_star=lstar)
    print(f"undiscounted  N = {N:6d}: J_av - l* = {float(e.excess_average_cost):.3e}")
big = [(n, e) for n, e in zip(Ns, excess) if n >= 10 and e > 0]
slope = np.polyfit(np.log([n for n, _ in big]), np.log([e for _, e in big]), 1)[0]
print(f"LDE-MPC log-log slope over N >= 10: {slope:.3f} (paper: about -2)")
