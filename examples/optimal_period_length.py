"""Fig. 'optimal_period_length': l^p(Pi^p), the best p-periodic orbit of each length, on a grid.

Run: python examples/optimal_period_length.py [SPACING] [P]   (default 0.048, 36)
"""

import sys

from finite_empc.models import harmonic_oscillator
from finite_empc.orbits import optimal_orbit, orbit_costs
from finite_empc.paper import PAPER_LSTAR, PAPER_P_STAR

spacing = float(sys.argv[1]) if len(sys.argv) > 1 else 0.048
P = int(sys.argv[2]) if len(sys.argv) > 2 else 36
system = harmonic_oscillator(spacing)
print(system, "spacing", system.spacing)
orbit = optimal_orbit(system)
print(f"optimal grid orbit: p* = {orbit.period}, l*_grid = {float(orbit.l_star):.6f} "
      f"(paper: p* = {PAPER_P_STAR}, l* = {PAPER_LSTAR})")
costs = orbit_costs(system, P)            # exact minimum over closed walks of each length p
for p, c in zip(costs.periods, costs.mean_costs):
    print(f"p = {p:3d}: l^p = {float(c):+.6f}" + (f"   <- multiple of {PAPER_P_STAR}" if p % PAPER_P_STAR == 0 else ""))
