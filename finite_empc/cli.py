"""Command line: ``finite-empc`` (also ``python -m finite_empc``).

Subcommands so far:

* ``demo``: the motivating example, Fig. 'fig_motiv_exmp' reproduced exactly
  next to the paper's printed numbers, and what the MPC feedback does.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _demo(args) -> int:
    from .dp import solve
    from .models import motivating_example
    from .paper import motivating_comparison

    rows = motivating_comparison(range(1, args.horizon + 1))
    out = sys.stdout
    out.write("Motivating example (Mueller and Gruene's Example 4, eps = 1/2), x0 = -1\n")
    out.write("J_N(x0,u1) - J_N(x0,u2): u1 goes to the orbit at once, u2 waits one step (negative: u1 better)\n\n")
    out.write(f"{'N':>3}  {'linear (exact)':>16} {'paper':>19}  {'undiscounted':>13} {'paper':>7}\n")
    worst = 0.0
    for r in rows:
        pl = "" if r.paper_linear is None else f"{r.paper_linear:.15g}"
        pu = "" if r.paper_undiscounted is None else f"{r.paper_undiscounted:g}"
        if r.paper_linear is not None:
            worst = max(worst, abs(float(r.linear) - r.paper_linear), abs(float(r.undiscounted) - r.paper_undiscounted))
        out.write(f"{r.N:>3}  {str(r.linear):>16} {pl:>19}  {str(r.undiscounted):>13} {pu:>7}\n")
    out.write(f"\nlargest deviation from the paper's printed numbers: {worst:.2e}\n")
    system = motivating_example()
    lin = solve(system, args.horizon, "linear")
    und = solve(system, args.horizon, "undiscounted")
    go_lin = [n for n in range(1, args.horizon + 1) if 0 in lin.first_inputs(-1, n)]
    go_und = [n for n in range(1, args.horizon + 1) if und.first_inputs(-1, n) == {0}]
    out.write(f"linear discount: u = 0 (go to the orbit) is optimal at x0 = -1 for N in {_ranges(go_lin)}\n")
    out.write(f"undiscounted:    u = 0 is the unique optimal first input for N in {_ranges(go_und)}\n")
    return 0


def _ranges(ns) -> str:
    ns = list(ns)
    if len(ns) > 6 and all(b - a == ns[1] - ns[0] for a, b in zip(ns, ns[1:])):
        return f"{{{ns[0]}, {ns[1]}, ..., {ns[-1]}}}"
    return "{" + ", ".join(map(str, ns)) + "}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="finite-empc", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the motivating example, exactly")
    demo.add_argument("--horizon", type=int, default=50, help="largest prediction horizon N (default 50)")
    demo.set_defaults(run=_demo)
    args = parser.parse_args(argv)
    if getattr(args, "horizon", 1) < 1:
        parser.error("--horizon must be >= 1")
    return args.run(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
