"""Online cost change: LDE-MPC needs no redesign, p*-step MPC needs the new period.

The paper's introduction argues that the p*-step MPC scheme of Müller and
Grüne (2016) depends on the optimal period length p*, so it must be redesigned
whenever the economic cost changes online, while linearly discounted MPC
(LDE-MPC) uses no system- or cost-specific knowledge. This script checks that
claim exactly on a small finite system whose optimal period changes from 4 to 5
when the stage cost switches at time t = 12:

* before the switch both schemes run on the old optimal orbit;
* after it, for every horizon N, LDE-MPC (linear discount, apply=1) reaches
  the new optimal orbit, for *every* selection among tied optimal inputs;
* the undiscounted 4-step scheme (the old p*) does not: for N <= 21 no
  selection of optimal inputs reaches it, for larger N only some selections do
  (the first-listed one and the worst one never do);
* the undiscounted 5-step scheme with the new p* reaches it again.

"Reaches" means: the asymptotic average cost J_inf^av equals the new l*. All
numbers are exact fractions; ``best``/``worst`` are the least and largest
J_inf^av over every selection of optimal inputs (``ties="all"``).

The system was found by the random search in :func:`search` (``--search SEED``
reruns it): random graphs of 4..8 states with integer costs 0..20, keeping
those where the old-p*-step scheme fails for every selection for many
horizons while LDE-MPC succeeds for every selection and every horizon.

Run: python examples/online_cost_change.py [--horizons 40] [--search SEED]
"""

from __future__ import annotations

import argparse
import random

from finite_empc import FiniteSystem, solve
from finite_empc.mpc import closed_loop
from finite_empc.orbits import optimal_orbit

#: (state, next state, cost before the switch, cost after the switch); the input is the next state.
TRANSITIONS = [
    (0, 2, 17, 16), (1, 2, 8, 9), (1, 6, 20, 1), (2, 3, 20, 12), (2, 7, 11, 17), (3, 5, 15, 14),
    (4, 1, 0, 1), (4, 3, 5, 19), (5, 4, 11, 20), (6, 3, 15, 5), (7, 4, 18, 7), (7, 6, 20, 4),
]
T_SWITCH = 12


def systems(transitions=TRANSITIONS):
    """The systems before and after the switch (same states and transitions)."""
    states = sorted({x for x, *_ in transitions} | {y for _, y, *_ in transitions})
    before = FiniteSystem.from_transitions([(x, y, y, a) for x, y, a, _ in transitions], states=states)
    after = FiniteSystem.from_transitions([(x, y, y, b) for x, y, _, b in transitions], states=states)
    return before, after


def schemes(p_old, p_new):
    return [("LDE-MPC", "linear", 1), ("undiscounted 1-step", "undiscounted", 1),
            (f"{p_old}-step (old p*)", "undiscounted", p_old), (f"{p_new}-step (new p*)", "undiscounted", p_new)]


def excess_table(before, after, horizons, t_switch=T_SWITCH):
    """Per horizon and scheme: (first-listed, best, worst) J_inf^av - l*_new after the switch."""
    old, new = optimal_orbit(before), optimal_orbit(after)
    x0 = old.states[0]
    sols = {d: (solve(before, max(horizons), d), solve(after, max(horizons), d)) for d in ("linear", "undiscounted")}
    table = {}
    for name, d, p in schemes(old.period, new.period):
        for N in horizons:
            if p > N:
                continue
            r = closed_loop(before, x0, horizon=N, discount=d, apply=p, steps=0, solution=sols[d][0],
                            switch=(t_switch, after, sols[d][1]), l_star=new, ties="all")
            table[name, N] = (r.excess_average_cost, r.selections.best - new.l_star,
                              r.selections.worst - new.l_star)
    return old, new, table


def search(seed, trials=6000, horizons=range(6, 41)):
    """Random search for a system where the old p* fails for every selection (prints what it finds)."""
    rng = random.Random(seed)
    for _ in range(trials):
        n = rng.randint(4, 8)
        tr = [(x, y, rng.randint(0, 20), rng.randint(0, 20))
              for x in range(n) for y in sorted(rng.sample(range(n), rng.randint(1, min(3, n))))]
        before, after = systems(tr)
        try:
            old, new, table = excess_table(before, after, horizons)
        except ValueError:  # no cycle, or a closed loop runs into a dead end
            continue
        if old.period in (1, new.period) or not new.unique:
            continue
        fails = [N for N in horizons if table[f"{old.period}-step (old p*)", N][1] > 0]
        lde_ok = all(table["LDE-MPC", N][2] == 0 for N in horizons)
        if lde_ok and len(fails) >= len(horizons) // 2:
            print(f"found: p* {old.period} -> {new.period}, old p* fails for every selection at N = {fails}")
            print("TRANSITIONS =", tr)
            return tr
    print("nothing found")
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--horizons", type=int, default=40, help="largest horizon N (default 40)")
    parser.add_argument("--search", type=int, metavar="SEED", help="rerun the random search with this seed")
    args = parser.parse_args()
    transitions = TRANSITIONS
    if args.search is not None:
        transitions = search(args.search) or TRANSITIONS
    before, after = systems(transitions)
    horizons = range(1, args.horizons + 1)
    old, new, table = excess_table(before, after, horizons)
    print(f"before the switch: p* = {old.period}, l* = {old.l_star}, orbit {old.states}")
    print(f"after the switch (t = {T_SWITCH}): p* = {new.period}, l* = {new.l_star}, orbit {new.states}")
    names = [name for name, *_ in schemes(old.period, new.period)]
    print("\nJ_inf^av - l*_new after the switch: first-listed [best, worst] over all selections")
    print(f"{'N':>3} " + " ".join(f"{n:>24}" for n in names))
    for N in horizons:
        cells = []
        for n in names:
            v = table.get((n, N))
            cells.append("-" if v is None else f"{v[0]} [{v[1]}, {v[2]}]")
        print(f"{N:>3} " + " ".join(f"{c:>24}" for c in cells))

    N = 10
    print(f"\nclosed loops for N = {N} from x0 = {old.states[0]} (the switch at t = {T_SWITCH}):")
    for name, d, p in schemes(old.period, new.period):
        r = closed_loop(before, old.states[0], horizon=N, discount=d, apply=p, steps=T_SWITCH + 20,
                        switch=(T_SWITCH, after), l_star=new)
        print(f"  {name:>22}: {' '.join(map(str, r.states))}   limit cycle {r.cycle.states}")

    def where(name, k, pred):
        return [N for N in horizons if (name, N) in table and pred(table[name, N][k])]

    print("\nfindings:")
    lde = names[0]
    print(f"  {lde}: every selection reaches the new orbit for N in "
          f"{_ranges(where(lde, 2, lambda v: v == 0))}; fails for N in {_ranges(where(lde, 2, lambda v: v > 0))}")
    for name in names[1:]:
        print(f"  {name}: every selection fails for N in {_ranges(where(name, 1, lambda v: v > 0))}; "
              f"first-listed fails for N in {_ranges(where(name, 0, lambda v: v > 0))}; "
              f"every selection reaches the orbit for N in {_ranges(where(name, 2, lambda v: v == 0))}")


def _ranges(ns):
    """'1..3, 7' for [1, 2, 3, 7]; 'none' for []."""
    if not ns:
        return "none"
    out, start, prev = [], ns[0], ns[0]
    for n in ns[1:] + [None]:
        if n is not None and n == prev + 1:
            prev = n
            continue
        out.append(f"{start}" if start == prev else f"{start}..{prev}")
        if n is not None:
            start = prev = n
    return ", ".join(out)


if __name__ == "__main__":
    main()
