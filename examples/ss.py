"""Fig. 'ss': undiscounted MPC (N = 27) on the gridded oscillator from x0^1, x0^2, x0^3.

Run: python examples/ss.py [SPACING] [OUT.png]   (default 0.02)
"""

import sys

from finite_empc import optimal_orbit, solve
from finite_empc.models import harmonic_oscillator, oscillator_initial_states
from finite_empc.mpc import closed_loop
from finite_empc.paper import PAPER_SS_HORIZON

spacing = float(sys.argv[1]) if len(sys.argv) > 1 else 0.02
system = harmonic_oscillator(spacing)
starts = {k: system.locate(v) for k, v in oscillator_initial_states().items()}
orbit = optimal_orbit(system, reachable_from=starts["x0^1"])
sol = solve(system, PAPER_SS_HORIZON, "undiscounted")
loops = {}
for name, x0 in starts.items():
    loops[name] = loop = closed_loop(system, x0, horizon=PAPER_SS_HORIZON, discount="undiscounted", steps=60,
                                     solution=sol, l_star=orbit)
    print(f"from {name}: transient {loop.transient_length} steps, limit cycle of period {loop.period}, "
          f"J_av - l*_grid = {float(loop.excess_average_cost):.4g}")

try:
    from finite_empc.plot import plot_trajectories

    ax = plot_trajectories([system.points[list(loop.states)] for loop in loops.values()], list(loops),
                           system.points[list(orbit.states)], box=1.05)
    ax.figure.savefig(sys.argv[2] if len(sys.argv) > 2 else "ss.png", dpi=120)
except ImportError as err:
    print(err)
