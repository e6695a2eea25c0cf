"""Figs. 'aap' and 'tp': J_av - l* and J^tr of the three MPC schemes for N = 2..50 from x0^1.

The undiscounted MPC mu_N^1, LDE-MPC mu_N^beta and Mueller and Gruene's
6-step MPC nu_N, all from one DP solve per discount.

Run: python examples/aap_tp.py [SPACING]   (default 0.02)
"""

import sys

from finite_empc import optimal_orbit
from finite_empc.mpc import horizon_sweep
from finite_empc.models import harmonic_oscillator, oscillator_initial_states

spacing = float(sys.argv[1]) if len(sys.argv) > 1 else 0.02
system = harmonic_oscillator(spacing)
x0 = system.locate(oscillator_initial_states()["x0^1"])
orbit = optimal_orbit(system, reachable_from=x0)
schemes = [("undiscounted", "undiscounted", 1), ("linear", "linear", 1), ("6-step", "undiscounted", 6)]
table = horizon_sweep(system, x0, range(2, 51), schemes, l_star=orbit, p=6)
print(f"{system}: l*_grid = {float(orbit.l_star):.6f}, p*_grid = {orbit.period}")
print("  N " + "".join(f"{name + ' J_av-l*':>22}{'J^tr':>9}" for name, *_ in schemes))
for N in range(2, 51):
    rows = [r for r in table if r["horizon"] == N]
    print(f"{N:3d} " + "".join(f"{float(r['excess']):22.3g}{float(r['transient']):9.4f}" for r in rows))
