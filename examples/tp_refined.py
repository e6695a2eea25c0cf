"""Fig. 'tp' (and 'aap') with continuous closed loops: grid-seeded local solves at every MPC step.

For each horizon N, LDE-MPC from x0^1 on the continuous oscillator: every step
solves the horizon-N problem with SLSQP from the grid's optimal open loops
(horizons N-6..N+6 at the first step), see docs/refine.md. Prints J^tr and
J_av - l* next to the paper's values.

Run: python examples/tp_refined.py [SPACING] [N ...]   (default 0.04, N = 15 18 24 30)
"""

import sys

from finite_empc import optimal_orbit, solve
from finite_empc.continuous.refine import refine_closed_loop, refine_orbit
from finite_empc.models import harmonic_oscillator, oscillator_initial_states
from finite_empc.paper import paper_series

spacing = float(sys.argv[1]) if len(sys.argv) > 1 else 0.04
horizons = [int(a) for a in sys.argv[2:]] or [15, 18, 24, 30]
system = harmonic_oscillator(spacing)
x1 = oscillator_initial_states()["x0^1"]
ref = refine_orbit(system, optimal_orbit(system, reachable_from=system.locate(x1)))
sol = solve(system, max(horizons) + 6, "linear")
tp = dict(zip(*(list(map(int, paper_series("tp")["linear"][0])), paper_series("tp")["linear"][1])))
aap = dict(zip(*(list(map(int, paper_series("aap")["linear"][0])), paper_series("aap")["linear"][1])))
print(f"{system}; refined l* = {ref.l_star:.10f}")
print(f"{'N':>3} {'J^tr':>12} {'paper':>12} {'J_av - l*':>12} {'paper':>12}")
for N in horizons:
    cl = refine_closed_loop(system, x1, horizon=N, steps=42, solution=sol, l_star=ref, spread=6, spread_steps=1)
    print(f"{N:3d} {cl.transient_performance(25):12.7f} {tp.get(N, float('nan')):12.7f} "
          f"{cl.final_average_cost() - ref.l_star:12.4e} {aap.get(N, float('nan')):12.4e}")
