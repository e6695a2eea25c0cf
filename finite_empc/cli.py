"""Command line: ``finite-empc`` (also ``python -m finite_empc``).

Subcommands:

* ``paper --out DIR [--quick | --fine] [--certify | --certify-long]``: reproduce the paper's figures
  (data as CSV, PNGs with the ``plot`` extra, and ``REPORT.md``).
* ``demo``: the motivating example, exactly, on the terminal.
* ``orbit FILE``: the optimal periodic orbit, storage function and margin.
* ``solve FILE --horizon N [--discount D] [--x0 X]``: value functions.
* ``closed-loop FILE --x0 X --horizon N [--scheme S] [--apply P] [--steps T]``.
* ``discounts [--system motivating|oscillator|growth] [--horizon N] [--discount D ...] [--out DIR]``:
  the discount study (:func:`~finite_empc.mpc.discount_sweep`,
  :mod:`finite_empc.paper.discounts`): on the motivating example (exact) and
  the oscillator grid per discount family the first optimal horizon and
  ``J^tr`` (``--continuous N ...``: also continuous closed loops); on the growth
  model ``J_av - l*`` and its fitted slope; ``--out`` writes ``discounts.csv``.

``FILE`` is a CSV or JSON list of transitions ``state,input,next_state,cost``
(see :mod:`finite_empc.io`). ``--json`` prints machine-readable output. Errors
go to stderr with exit status 2; nothing is printed before a command has
finished computing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from fractions import Fraction

__all__ = ["main"]


class CLIError(Exception):
    """An error to report on stderr with exit status 2."""


# ------------------------------------------------------------------ helpers
def _num(v):
    """A number for JSON: Fraction as 'p/q' string (ints as int), floats as float, inf as 'inf'."""
    if isinstance(v, Fraction):
        return v.numerator if v.denominator == 1 else f"{v.numerator}/{v.denominator}"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, (int, float)):
        return v
    return str(v)


def _label(v):
    return list(v) if isinstance(v, tuple) else v if isinstance(v, (int, float, str)) else str(v)


def _show(v) -> str:
    if isinstance(v, Fraction):
        return str(v) if v.denominator == 1 else f"{v} (= {float(v):.10g})"
    if isinstance(v, float):
        return f"{v:.10g}"
    return str(v)


def _load(args):
    from .io import load_system

    exact = True if args.exact else (False if args.float else None)
    return load_system(args.file, exact=exact)


def _state(system, text):
    from .io import parse_label

    x = parse_label(text)
    if x not in system:
        shown = ", ".join(map(repr, system.states[:10]))
        raise CLIError(f"--x0 {text!r} is not a state of the system (states: {shown}{', ...' if system.n_states > 10 else ''})")
    return x


def _discount(text):
    from .discount import as_discount

    try:
        return as_discount(text)
    except (ValueError, TypeError) as err:
        raise CLIError(f"--discount {text!r}: {err}") from None


def _emit(args, data: dict, lines: list[str]):
    if args.json:
        sys.stdout.write(json.dumps(data, indent=2) + "\n")
    else:
        sys.stdout.write("\n".join(lines) + "\n")


# ------------------------------------------------------------------ commands
def _demo(args) -> int:
    from .dp import solve
    from .models import motivating_example
    from .paper import motivating_comparison

    rows = motivating_comparison(range(1, args.horizon + 1))
    lines = ["Motivating example (Mueller and Gruene's Example 4, eps = 1/2), x0 = -1",
             "J_N(x0,u1) - J_N(x0,u2): u1 goes to the orbit at once, u2 waits one step (negative: u1 better)", "",
             f"{'N':>3}  {'linear (exact)':>16} {'paper':>19}  {'undiscounted':>13} {'paper':>7}"]
    worst = 0.0
    for r in rows:
        pl = "" if r.paper_linear is None else f"{r.paper_linear:.15g}"
        pu = "" if r.paper_undiscounted is None else f"{r.paper_undiscounted:g}"
        if r.paper_linear is not None:
            worst = max(worst, abs(float(r.linear) - r.paper_linear), abs(float(r.undiscounted) - r.paper_undiscounted))
        lines.append(f"{r.N:>3}  {str(r.linear):>16} {pl:>19}  {str(r.undiscounted):>13} {pu:>7}")
    lines.append(f"\nlargest deviation from the paper's printed numbers: {worst:.2e}")
    system = motivating_example()
    lin = solve(system, args.horizon, "linear")
    und = solve(system, args.horizon, "undiscounted")
    go_lin = [n for n in range(1, args.horizon + 1) if 0 in lin.first_inputs(-1, n)]
    go_und = [n for n in range(1, args.horizon + 1) if und.first_inputs(-1, n) == {0}]
    lines.append(f"linear discount: u = 0 (go to the orbit) is optimal at x0 = -1 for N in {_ranges(go_lin)}")
    lines.append(f"undiscounted:    u = 0 is the unique optimal first input for N in {_ranges(go_und)}")
    data = {"rows": [{"N": r.N, "linear": _num(r.linear), "undiscounted": _num(r.undiscounted),
                      "paper_linear": r.paper_linear, "paper_undiscounted": r.paper_undiscounted} for r in rows],
            "max_deviation_from_paper": worst}
    _emit(args, data, lines)
    return 0


def _ranges(ns) -> str:
    ns = list(ns)
    if len(ns) > 6 and all(b - a == ns[1] - ns[0] for a, b in zip(ns, ns[1:])):
        return f"{{{ns[0]}, {ns[1]}, ..., {ns[-1]}}}"
    return "{" + ", ".join(map(str, ns)) + "}"


def _solve(args) -> int:
    from .dp import solve

    system = _load(args)
    sol = solve(system, args.horizon, _discount(args.discount))
    N = args.horizon
    data = {"discount": args.discount, "horizon": N, "exact": system.exact}
    lines = [f"{system!r}, discount {args.discount}, horizon {N}"]
    if args.x0 is not None:
        x0 = _state(system, args.x0)
        rows = [(n, sol.value(x0, n), sorted(sol.first_inputs(x0, n), key=repr)) for n in range(1, N + 1)]
        data["x0"] = _label(x0)
        data["values"] = [{"n": n, "value": _num(v), "first_inputs": [_label(u) for u in us]} for n, v, us in rows]
        lines += ["", f"{'n':>4}  {'V_n(x0)':>24}  optimal first inputs"]
        lines += [f"{n:>4}  {_show(v):>24}  {', '.join(map(repr, us)) or '(infeasible)'}" for n, v, us in rows]
        if math.isfinite(rows[-1][1]):
            states, inputs = sol.open_loop(x0, N)
            data["open_loop"] = {"states": [_label(s) for s in states], "inputs": [_label(u) for u in inputs]}
            lines += ["", f"an optimal open loop (first-listed rule): states {list(states)}", f"  inputs {list(inputs)}"]
    else:
        vals = sol.values(N)
        data["values"] = [{"state": _label(x), "value": _num(v),
                           "first_inputs": [_label(u) for u in sorted(sol.first_inputs(x, N), key=repr)]}
                          for x, v in zip(system.states, vals)]
        lines += ["", f"{'state':>10}  {'V_N(x)':>24}  optimal first inputs"]
        lines += [f"{d['state']!r:>10}  {_show(v):>24}  {', '.join(map(repr, d['first_inputs'])) or '(infeasible)'}"
                  for d, v in zip(data["values"], vals)]
    _emit(args, data, lines)
    return 0


def _orbit(args) -> int:
    from .dissipativity import storage_function
    from .orbits import optimal_orbit

    system = _load(args)
    orbit = optimal_orbit(system)
    cert = storage_function(system, orbit)
    data = {"l_star": _num(orbit.l_star), "period": orbit.period, "minimal": orbit.minimal,
            "unique": getattr(orbit, "unique", None),
            "states": [_label(s) for s in orbit.states], "inputs": [_label(u) for u in orbit.inputs],
            "margin": _num(cert.margin), "bar_lambda": _num(cert.bar_lambda),
            "storage": [{"state": _label(x), "value": _num(v)} for x, v in cert.storage.items()]}
    lines = [f"{system!r}",
             f"optimal orbit: l* = {_show(orbit.l_star)}, p* = {orbit.period}, minimal: {orbit.minimal}",
             f"  states {list(orbit.states)}", f"  inputs {list(orbit.inputs)}",
             f"strict-dissipativity margin (largest over storage functions): {_show(cert.margin)}"
             + ("  -> strictly dissipative" if cert.margin > 0 else "  -> NOT strictly dissipative w.r.t. this orbit"),
             f"bar_lambda = max |lambda| = {_show(cert.bar_lambda)}", "storage lambda:"]
    lines += [f"  {x!r:>10}: {_show(v)}" for x, v in cert.storage.items()]
    _emit(args, data, lines)
    return 0


def _closed_loop(args) -> int:
    from .mpc import PAPER_SCHEMES, closed_loop
    from .orbits import optimal_orbit

    system = _load(args)
    x0 = _state(system, args.x0)
    scheme = args.scheme
    discount, apply = next((d, a) for name, d, a in PAPER_SCHEMES if name == scheme)
    if args.apply is not None:
        apply = args.apply
    elif apply == "p*":
        apply = optimal_orbit(system).period
    if apply < 1 or apply > args.horizon:
        raise CLIError(f"--apply {apply}: expected 1 <= P <= horizon ({args.horizon})")
    loop = closed_loop(system, x0, horizon=args.horizon, discount=discount, steps=args.steps, apply=apply)
    data = {"scheme": scheme, "discount": discount, "apply": apply, "horizon": args.horizon, "x0": _label(x0),
            "states": [_label(s) for s in loop.states], "inputs": [_label(u) for u in loop.inputs],
            "costs": [_num(c) for c in loop.costs], "average_cost": _num(loop.average_cost),
            "transient_length": loop.transient_length, "period": loop.period}
    lines = [f"{system!r}", f"scheme {scheme} (discount {discount}, apply {apply}), horizon {args.horizon}, x0 = {x0!r}",
             f"states: {list(loop.states)}", f"inputs: {list(loop.inputs)}",
             f"limit cycle after {loop.transient_length} steps, period {loop.period}",
             f"asymptotic average cost J_av = {_show(loop.average_cost)}"]
    _emit(args, data, lines)
    return 0


def _discount_rows(sweep, N: int, ties: bool) -> list:
    rows = []
    first = sweep.first_optimal_horizons()
    for name in sweep.discounts:
        t = sweep.where(discount=name)
        fails = [int(n) for n, ok in zip(t["horizon"], t["reaches_orbit"]) if not ok]
        last = t.table[-1]
        rows.append({"discount": name, "first_optimal_horizon": first[name],
                     "some_selection_from": sweep.first_optimal_horizon(name, "some") if ties else None,
                     "horizons_missing_orbit": fails, "excess_at_N": _num(last["excess"]),
                     "transient_at_N": _num(last["transient"])})
    return rows


def _discount_lines(rows, N: int, ties: bool) -> list:
    lines = ["first optimal N: least N from which mu_N reaches the optimal orbit for every larger N (first-listed "
             "optimal inputs)" + ("; some sel.: the same for the best selection among ties" if ties else ""), "",
             f"{'discount':<36} {'first N':>7} " + (f"{'some sel.':>9} " if ties else "")
             + f" {'J^tr at N=' + str(N):>18}  horizons missing the orbit"]
    for r in rows:
        fails = _ranges(r["horizons_missing_orbit"]) if r["horizons_missing_orbit"] else "-"
        fo = "-" if r["first_optimal_horizon"] is None else r["first_optimal_horizon"]
        ss = "-" if r["some_selection_from"] is None else r["some_selection_from"]
        tr = r["transient_at_N"]
        tr = f"{tr:.10g}" if isinstance(tr, float) else str(tr)
        lines.append(f"{r['discount']:<36} {fo!s:>7} " + (f"{ss!s:>9} " if ties else "") + f" {tr:>18}  {fails}")
    return lines


def _discounts(args) -> int:
    from pathlib import Path

    from .mpc import discount_sweep, study_discounts

    ds = [_discount(d) for d in args.discount] if args.discount else study_discounts()
    N = args.horizon if args.horizon is not None else (160 if args.system == "growth" else 50)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    def say(msg):
        sys.stderr.write(f"{msg}\n")
        sys.stderr.flush()

    data, figure = {"system": args.system}, None
    if args.system == "growth":
        from .paper.discounts import DISCOUNT_GROWTH_HORIZONS, growth_rates, rate_text

        Ns = sorted({n for n in DISCOUNT_GROWTH_HORIZONS["fine"] if n <= N} | {N})
        say(f"growth steady states: {len(ds)} discounts, N = {', '.join(map(str, Ns))}")
        g = growth_rates(ds, Ns)
        lines = [f"Discount study: economic growth, J_av - l* at the closed-loop steady state (IPOPT, tol {g.tolerance:g}; "
                 f"convex, so the local optima are global), {g.solves} solves, {g.elapsed:.1f} s",
                 "slope: log-log slope over the rows with N >= 10 within the solver's accuracy "
                 "(the paper: -2 for linear discounting); rate: the better fit of a power law or a geometric decay", "",
                 f"{'discount':<36} {'slope':>8} {'rate':>10}  " + "  ".join(f"{'N=' + str(n):>9}" for n in Ns)]
        rows = []
        for name in g.discounts:
            hs, es, ok = g.excess[name]
            rows.append({"discount": name, "slope": g.slopes[name], "rate": list(g.rates[name]),
                         "excess": dict(zip(hs, es)), "precise": dict(zip(hs, ok))})
            cells = "  ".join(f"{e:9.2e}" if good else f"{'(' + format(e, '.0e') + ')':>9}" for e, good in zip(es, ok))
            lines.append(f"{name:<36} {g.slopes[name]:8.3f} {rate_text(g.rates[name]):>10}  {cells}")
        lines.append("(values in parentheses: below the solver's accuracy)")
        data.update(horizons=Ns, rows=rows)
        if out is not None:
            import csv

            with open(out / "discounts.csv", "w", newline="") as fh:
                w = csv.writer(fh, lineterminator="\n")
                w.writerow(["discount", "N", "Jav_minus_lstar", "precise"])
                w.writerows(g.rows())

        def figure(plot):
            series = {n: (g.excess[n][0], [e if ok else float("nan") for e, ok in zip(*g.excess[n][1:])])
                      for n in g.discounts}
            return plot.plot_convergence(series, slopes=g.slopes)
    elif args.system == "oscillator":
        from .paper.discounts import continuous_oscillator_discounts, oscillator_discounts

        if N < 2:
            raise CLIError(f"--horizon {N}: the oscillator study runs N = 2..horizon; expected a horizon >= 2")
        sweep, s, orbit = oscillator_discounts(args.spacing, range(2, N + 1), ds, T0=args.T0, say=say)
        rows = _discount_rows(sweep, N, False)
        lines = [f"Discount study: harmonic oscillator grid, {s.n_states} states (spacing {args.spacing}), x0^1, "
                 f"N = 2..{N}, l*_grid = {float(sweep.l_star):.10f}, float64 (tolerance {float(sweep.tolerance):.2g})"]
        lines += _discount_lines(rows, N, False)
        data.update(horizons=[2, N], l_star=float(sweep.l_star), rows=rows, states=s.n_states)
        if out is not None:
            sweep.to_csv(out / "discounts.csv")
        if args.continuous:
            from .models import harmonic_oscillator, oscillator_initial_states
            from .orbits import optimal_orbit

            seed = harmonic_oscillator(args.seed_spacing, orbit_points=False)
            seed_orbit = optimal_orbit(seed, reachable_from=seed.locate(oscillator_initial_states()["x0^1"]))
            say(f"continuous loops (IPOPT, seeded by the {seed.n_states}-state grid): {len(ds)} discounts, "
                f"N = {', '.join(map(str, args.continuous))}")
            total = len(ds) * len(args.continuous)
            step = max(1, total // 10)
            cont, ref = continuous_oscillator_discounts(
                seed, seed_orbit, args.continuous, ds,
                progress=lambda k, n: say(f"continuous loops: {k}/{n}") if k % step == 0 or k == n else None)
            crow = _discount_rows(cont, max(args.continuous), False)
            lines += ["", f"continuous closed loops (IPOPT, local optima), l* = {ref.l_star:.12f} "
                          f"(6-periodic, local); reaches the orbit: J_av - l* <= {cont.tolerance:g}", ""]
            lines += [f"{'discount':<36} " + "  ".join(f"{'N=' + str(n):>12}" for n in args.continuous)]
            for name in cont.discounts:
                t = cont.where(discount=name)
                lines.append(f"{name:<36} " + "  ".join(f"{e:12.4e}" for e in t["excess"]))
            lines.append("(J_av - l* per horizon)")
            data["continuous"] = crow
            if out is not None:
                cont.to_csv(out / "discounts_continuous.csv")
    else:
        from .models import motivating_example

        sweep = discount_sweep(motivating_example(), -1, ds, range(1, N + 1), T0=args.T0, ties="all")
        rows = _discount_rows(sweep, N, True)
        lines = [f"Discount study: motivating example, x0 = -1, N = 1..{N}, l* = {sweep.l_star}, exact"]
        lines += _discount_lines(rows, N, True)
        data.update(x0=-1, horizons=[1, N], l_star=_num(sweep.l_star), rows=rows)
        if out is not None:
            sweep.to_csv(out / "discounts.csv")
    if out is not None:
        lines.append(f"\nwrote {out / 'discounts.csv'}")
        data["csv"] = str(out / "discounts.csv")
        try:
            from . import plot

            plt = plot.require_matplotlib()
        except ImportError:
            lines.append("(no discounts.png: matplotlib is not installed, pip install 'finite_empc[plot]')")
        else:
            ax = figure(plot) if figure is not None else plot.plot_discount_sweep(sweep)
            ax.figure.savefig(out / "discounts.png", dpi=120)
            plt.close(ax.figure)
            lines.append(f"wrote {out / 'discounts.png'}")
            data["png"] = str(out / "discounts.png")
    _emit(args, data, lines)
    return 0


def _paper(args) -> int:
    from .paper import reproduce

    quality = "quick" if args.quick else "fine" if args.fine else "default"
    reproduce(args.out, quality=quality, log=sys.stderr, certify=args.certify or args.certify_long,
              certify_long=args.certify_long)
    return 0


# ------------------------------------------------------------------ main
def _parser() -> argparse.ArgumentParser:
    from .mpc import PAPER_SCHEMES

    parser = argparse.ArgumentParser(prog="finite-empc", description="Exact economic MPC on finite systems "
                                     "(Schwenkel et al., linearly discounted economic MPC).")
    sub = parser.add_subparsers(dest="command", required=True)

    def with_file(p):
        p.add_argument("file", help="CSV or JSON list of transitions state,input,next_state,cost")
        mode = p.add_mutually_exclusive_group()
        mode.add_argument("--exact", action="store_true", help="read decimals as exact fractions")
        mode.add_argument("--float", action="store_true", help="float64 arithmetic")
        p.add_argument("--json", action="store_true", help="machine-readable output")

    p = sub.add_parser("paper", help="reproduce the paper's figures into --out")
    p.add_argument("--out", required=True, help="output folder")
    q = p.add_mutually_exclusive_group()
    q.add_argument("--quick", action="store_true", help="coarse grids, under a minute (smoke tests, CI)")
    q.add_argument("--fine", action="store_true", help="finer grids, closer to the paper, longer")
    p.add_argument("--certify", action="store_true",
                   help="also certified continuous closed loops of Figs. 'aap', 'tp' and 'ss' and certified l^p for "
                        "p = 1..14, 16..19 (global optima proven in exact arithmetic; about 25 minutes)")
    p.add_argument("--certify-long", action="store_true",
                   help="--certify, certified l^15, l^20 and the disputed loops that take longer (undiscounted N = 20, "
                        "23: about 7 and 9 minutes on one core, l^20 about 17; the whole run about 47 minutes)")
    p.set_defaults(run=_paper)

    p = sub.add_parser("demo", help="the motivating example, exactly")
    p.add_argument("--horizon", type=int, default=50, help="largest prediction horizon N (default 50)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=_demo)

    p = sub.add_parser("orbit", help="optimal periodic orbit and dissipativity certificate")
    with_file(p)
    p.set_defaults(run=_orbit)

    p = sub.add_parser("solve", help="value functions for horizons 1..N")
    with_file(p)
    p.add_argument("--horizon", type=int, required=True)
    p.add_argument("--discount", default="linear", help="linear (default), undiscounted or exponential:B")
    p.add_argument("--x0", help="initial state (default: all states at horizon N)")
    p.set_defaults(run=_solve)

    p = sub.add_parser("closed-loop", help="simulate an MPC closed loop")
    with_file(p)
    p.add_argument("--x0", required=True)
    p.add_argument("--horizon", type=int, required=True)
    p.add_argument("--scheme", choices=[name for name, *_ in PAPER_SCHEMES], default="linear",
                   help="linear (LDE-MPC, default), undiscounted, or pstep (undiscounted, apply p*)")
    p.add_argument("--apply", type=int, default=None, help="inputs applied per solve (pstep default: p*)")
    p.add_argument("--steps", type=int, default=30)
    p.set_defaults(run=_closed_loop)

    p = sub.add_parser("discounts", help="the discount study: which discount works best? (beyond the paper)")
    p.add_argument("--system", choices=("motivating", "oscillator", "growth"), default="motivating",
                   help="motivating example (exact, default), oscillator grid from x0^1 (float), or the growth model "
                        "(continuous steady states, fitted slopes)")
    p.add_argument("--horizon", type=int, default=None, help="largest prediction horizon N (default 50; growth: 160)")
    p.add_argument("--spacing", type=float, default=0.01, help="oscillator grid spacing (default 0.01)")
    p.add_argument("--continuous", type=int, nargs="+", metavar="N",
                   help="oscillator: also continuous closed loops (IPOPT) at these horizons")
    p.add_argument("--seed-spacing", type=float, default=0.03,
                   help="oscillator --continuous: spacing of the grid whose open loops seed the solves (default 0.03)")
    p.add_argument("--discount", action="append", metavar="D",
                   help="a discount to study (repeatable; default: every family, e.g. power:2, flat_linear:5)")
    p.add_argument("--T0", type=int, default=25,
                   help="J^tr averages J_T - T l* from T = T0 (default 25; motivating and oscillator)")
    p.add_argument("--out", help="folder for discounts.csv and discounts.png")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=_discounts)
    return parser


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    for name in ("horizon", "steps", "T0"):
        if getattr(args, name, 1) is not None and getattr(args, name, 1) < 1:
            parser.error(f"--{name} must be >= 1")
    try:
        return args.run(args)
    except CLIError as err:
        sys.stderr.write(f"finite-empc: error: {err}\n")
        return 2
    except (ValueError, TypeError, OSError) as err:
        sys.stderr.write(f"finite-empc: error: {err}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
