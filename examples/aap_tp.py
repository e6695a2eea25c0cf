"""Figs. 'aap' and 'tp': J_av - l* and J^tr of the three MPC schemes for N = 2..50 from x0^1.

The schemes of :data:`finite_empc.mpc.PAPER_SCHEMES`: undiscounted MPC
mu_N^1, LDE-MPC mu_N^beta and Mueller and Gruene's p*-step MPC nu_N (here
p*_grid = 6), all from one DP solve per discount. J^tr averages J_T - T l*
over T = 25..30, as the paper.

Run: python examples/aap_tp.py [SPACING]   (default 0.02)
"""

import sys

from finite_empc import optimal_orbit
from finite_empc.models import harmonic_oscillator, oscillator_initial_states
from finite_empc.mpc import PAPER_SCHEMES, horizon_sweep
from finite_empc.paper import PAPER_HORIZONS, PAPER_P_STAR, PAPER_T0

spacing = float(sys.argv[1]) if len(sys.argv) > 1 else 0.02
system = harmonic_oscillator(spacing)
x0 = system.locate(oscillator_initial_states()["x0^1"])
orbit = optimal_orbit(system, reachable_from=x0)
table = horizon_sweep(system, x0, PAPER_HORIZONS, PAPER_SCHEMES, l_star=orbit, T0=PAPER_T0, p=PAPER_P_STAR)
print(f"{system}: l*_grid = {float(orbit.l_star):.6f}, p*_grid = {orbit.period}")
print("  N " + "".join(f"{name + ' J_av-l*':>22}{'J^tr':>9}" for name, *_ in PAPER_SCHEMES))
for N in PAPER_HORIZONS:
    print(f"{N:3d} " + "".join(f"{float(r['excess']):22.3g}{float(r['transient']):9.4f}" for r in table.where(horizon=N)))
