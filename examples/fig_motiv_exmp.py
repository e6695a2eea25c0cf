"""Fig. 'fig_motiv_exmp': the motivating example, exactly.

Compares, from x0 = -1, going to the optimal orbit at once (u1) with waiting
one step (u2), under the linear discount and without discount, for
N = 1..50; prints the exact differences next to the paper's numbers and
saves the figure when matplotlib is installed.

Run: python examples/fig_motiv_exmp.py [OUT.png]
"""

import sys

from finite_empc import solve
from finite_empc.models import motivating_example
from finite_empc.paper import motivating_comparison

rows = motivating_comparison(range(1, 51))
print(f"{'N':>3} {'linear':>10} {'paper':>20} {'undiscounted':>13}")
for r in rows[:12]:
    print(f"{r.N:>3} {str(r.linear):>10} {r.paper_linear:>20} {str(r.undiscounted):>13}")
print("...")

# what the MPC feedback does at x0 = -1: the set of all optimal first inputs
system = motivating_example()
lin, und = solve(system, 50, "linear"), solve(system, 50, "undiscounted")
for N in (1, 2, 3, 27):
    print(f"N = {N:2}: linear first inputs {set(lin.first_inputs(-1, N))}, "
          f"undiscounted {set(und.first_inputs(-1, N))}")

try:
    from finite_empc.plot import plot_motivating
except ImportError:
    sys.exit(0)
try:
    ax = plot_motivating(rows)
except ImportError as err:
    print(err)
else:
    ax.figure.savefig(sys.argv[1] if len(sys.argv) > 1 else "fig_motiv_exmp.png", dpi=120)
