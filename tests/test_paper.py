"""Smoke test of the paper reproduction (`finite-empc paper --quick`) and the paper data."""

import csv
from fractions import Fraction

import pytest
import numpy as np

from finite_empc import paper
from finite_empc.cli import main
from finite_empc.paper.motivating import fig_motiv_exmp

EXPECTED = ["REPORT.md", "fig_motiv_exmp.csv", "optimal_period_length.csv", "ss.csv", "aap_tp.csv", "conv_speed.csv",
            "tp_aap_refined.csv", "ss_refined.csv", "conv_speed_refined.csv", "discounts_motivating.csv",
            "discounts_oscillator.csv", "discounts_oscillator_continuous.csv", "discounts_growth.csv"]
PNGS = ["fig_motiv_exmp.png", "motivating_system.png", "optimal_period_length.png", "ss.png", "aap.png", "tp.png",
        "conv_speed.png", "tp_refined.png", "discounts_oscillator.png", "discounts_growth.png"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--quick", "--out", str(out)]) == 0
    return out


def test_quick_run_writes_every_file(quick_run):
    for name in EXPECTED + PNGS:
        assert (quick_run / name).is_file(), name
        assert (quick_run / name).stat().st_size > 0, name
    report = (quick_run / "REPORT.md").read_text()
    for fig in ("fig_motiv_exmp", "optimal_period_length", "'ss'", "'aap'", "'tp'", "conv_speed",
                "Beyond the paper: which discount works best?"):
        assert fig in report, fig


def test_quick_run_csv_cells_are_plain_numbers(quick_run):
    """No cell carries a numpy repr (numpy >= 2 writes ``np.float64(0.1)`` for repr); Fig. 'ss' states parse."""
    for path in quick_run.glob("*.csv"):
        assert "np." not in path.read_text(), path.name
    rows = list(csv.DictReader(open(quick_run / "ss.csv")))
    assert rows and all(abs(float(r["x1"])) <= 1 and abs(float(r["x2"])) <= 1 for r in rows)


def test_quick_run_motivating_numbers_exact(quick_run):
    with open(quick_run / "fig_motiv_exmp.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 50
    for r in rows:
        N = int(r["N"])
        assert Fraction(r["linear"]) == (Fraction(-(N - 1), 4 * N) if N % 2 else Fraction(-(N + 2), 4 * N))
        assert abs(float(Fraction(r["linear"])) - float(r["paper_linear"])) < 1e-11
        assert Fraction(r["undiscounted"]) == (0 if N == 1 else Fraction(1, 2) if N % 2 else -1)


def test_quick_run_oscillator_table_complete(quick_run):
    with open(quick_run / "aap_tp.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["N"]) for r in rows] == list(range(2, 51))
    # LDE-MPC reaches the optimal grid orbit for large horizons even on the coarse grid
    assert all(abs(float(r["linear_Jav_minus_lstar"])) < 1e-9 for r in rows if int(r["N"]) >= 40)


def test_quick_run_refined_loops_match_the_paper(quick_run):
    """Even on the coarse plain quick grid, the grid-seeded continuous loops give the paper's J^tr and J_av."""
    with open(quick_run / "tp_aap_refined.csv") as f:
        rows = {(r["scheme"], int(r["N"])): r for r in csv.DictReader(f)}
    for key in (("linear", 15), ("linear", 18), ("linear", 24), ("pstep", 13)):
        r = rows[key]
        assert abs(float(r["Jtr_refined"]) - float(r["Jtr_paper"])) < 1e-6, key
        assert abs(float(r["Jav_minus_lstar_refined"]) - float(r["Jav_paper"])) < 1e-8, key
        assert float(r["max_violation"]) < 1e-9
    assert "N = 9, undiscounted" in (quick_run / "REPORT.md").read_text()
    with open(quick_run / "conv_speed_refined.csv") as f:
        growth = list(csv.DictReader(f))
    assert {r["series"] for r in growth} == {"linear", "undiscounted"}
    assert all(abs(float(r["ratio"]) - 1) < 1e-4 for r in growth)  # the grid alone: 0.6..1.3 on this grid


def test_without_matplotlib_data_only(tmp_path, monkeypatch):
    import finite_empc.plot as plot

    def missing():
        raise ImportError("plotting needs matplotlib: pip install 'finite_empc[plot]'")

    monkeypatch.setattr(plot, "require_matplotlib", missing)
    monkeypatch.setattr(paper.run, "FIGURES", [fig_motiv_exmp])
    report = paper.reproduce(tmp_path, quality="quick", log=None)
    assert "data only" in report.read_text()
    assert not list(tmp_path.glob("*.png"))
    assert (tmp_path / "fig_motiv_exmp.csv").is_file()


def test_bad_quality(tmp_path):
    with pytest.raises(ValueError, match="quality"):
        paper.reproduce(tmp_path, quality="best")


def test_paper_data_sources():
    for name in ("fig_motiv_exmp", "optimal_period_length", "ss", "aap", "tp", "conv_speed"):
        assert paper.paper_table(name), name
    aap = paper.paper_series("aap")
    assert set(aap) == {"undiscounted", "linear", "pstep"}
    assert len(aap["linear"][0]) == 49 and aap["linear"][0][0] == 2


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise(tmp_path):
    import io

    from finite_empc.paper.run import Run

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for log, bar in ((Terminal(), True), (io.StringIO(), False)):
        run = Run(tmp_path, "quick", log)
        assert run.map(lambda x: x + 1, range(4), 1, "steps", "steps") == [1, 2, 3, 4]
        text = log.getvalue()
        assert ("\r" in text and "[########################] steps: 4/4 steps" in text) == bar
        assert "steps: 4/4 steps" in text and "steps/s" in text and text.endswith("s left\n")


def test_certified_tasks_split_the_30_minute_run_from_the_long_one():
    """--certify: N = 2..14, the claim's horizons and the loops that move beyond N = 14; --certify-long adds the long
    disputed ones, each loop once, the longest horizon first."""
    from finite_empc.paper.certified import (LONG_HORIZONS, LONG_RUN_HORIZONS, MOVING_HORIZONS, certified_tasks)

    schemes = {"linear": ("linear", 1), "pstep": ("undiscounted", 6), "undiscounted": ("undiscounted", 1)}
    short, extra = certified_tasks(schemes, False)
    assert extra == MOVING_HORIZONS and {(k, N) for k, N in short if N > 14} == {
        *(("undiscounted", N) for N in LONG_HORIZONS["undiscounted"]),
        *((k, N) for k, Ns in MOVING_HORIZONS.items() for N in Ns)}
    assert ("pstep", 5) not in short and ("pstep", 6) in short
    assert len(short) == len(set(short)) == 13 + 13 + 9 + 3 + 2 + 6 + 3
    full, extra = certified_tasks(schemes, True)
    assert set(full) == set(short) | {(k, N) for k, Ns in LONG_RUN_HORIZONS.items() for N in Ns}
    assert not set(short) & {(k, N) for k, Ns in LONG_RUN_HORIZONS.items() for N in Ns}
    assert len(full) == len(set(full)) and [N for _, N in full] == sorted((N for _, N in full), reverse=True)
    assert extra["undiscounted"] == tuple(sorted({*MOVING_HORIZONS["undiscounted"], *LONG_RUN_HORIZONS["undiscounted"]}))


def test_the_long_loops_searches_get_the_long_limits(monkeypatch):
    """The claim's horizons and --certify-long's loops get LONG_TIME_LIMIT and LONG_MAX_NODES, the others the
    defaults (undiscounted N = 29 needs 115,405 nodes in one search)."""
    import finite_empc.continuous as continuous
    import finite_empc.paper.certified as certified
    from finite_empc.errors import InfeasibleError

    seen = {}

    def spy(model, x0, N, *args, **kw):
        seen[N] = (kw["time_limit"], kw["max_nodes"])
        raise InfeasibleError("spy")  # the task reports a failed loop; nothing is solved

    monkeypatch.setattr(continuous, "closed_loop", spy)
    monkeypatch.setitem(certified._WORK, "schemes", {"undiscounted": ("undiscounted", 1)})
    monkeypatch.setitem(certified._WORK, "l_star", -0.2)
    for N in (14, *certified.LONG_HORIZONS["undiscounted"], *certified.LONG_RUN_HORIZONS["undiscounted"]):
        assert certified._task(("undiscounted", N)).failure == "spy"
    assert seen.pop(14) == (certified.TIME_LIMIT, 100_000)
    assert set(seen.values()) == {(certified.LONG_TIME_LIMIT, certified.LONG_MAX_NODES)}
    assert certified.LONG_MAX_NODES > 115_405


def test_certified_loops_report(tmp_path, monkeypatch):
    """``paper --certify``'s study on two short horizons: every step certified and determined, a verdict each."""
    pytest.importorskip("casadi")
    pytest.importorskip("scipy")
    import finite_empc.paper.certified as certified
    from finite_empc.paper.report import write_report
    from finite_empc.paper.run import Run

    assert [N for N in range(30) if certified._claimed(N)] == list(certified.LONG_HORIZONS["undiscounted"])
    monkeypatch.setattr(certified, "CERTIFY_HORIZONS", range(2, 3))
    monkeypatch.setattr(certified, "LONG_HORIZONS", {"undiscounted": (3, 4)})  # as the claim's N = 15, 21, 27
    monkeypatch.setattr(certified, "MOVING_HORIZONS", {"linear": (2, 3)})  # (linear, 2) is a task already
    monkeypatch.setattr(certified, "_claimed", lambda N: N >= 3)
    monkeypatch.setattr(certified, "CERTIFY_STEPS", 31)
    monkeypatch.setattr(certified, "SS_HORIZON", 3)  # the paper's x0^2 loop is the certified MPC's at N = 3
    monkeypatch.setattr(certified, "LONG_RUN_HORIZONS", {"linear": (6,)})  # as undiscounted N = 20, --certify-long
    run = Run(tmp_path, "quick", None)
    run.settings = {**run.settings, "certify_long": True}
    study = certified.certified_oscillator(run)
    assert set(study.results) == {("undiscounted", 2), ("linear", 2), ("undiscounted", 3), ("undiscounted", 4),
                                  ("linear", 3), ("linear", 6)}
    from finite_empc.paper._text import spans

    assert spans((15, 16, 17, 20, 22, 23)) == "15..17, 20, 22, 23" and spans(range(1, 15)) == "1..14"
    for (name, N), r in study.results.items():
        jav, gap, undetermined, ok, leaves = r.excess, r.worst_gap, r.undetermined, r.certified, r.leaves_at
        assert ok and gap <= 1e-9 and (undetermined == () or N == 4) and r.failure is None
        # N = 2, 3: the certified MPC stays at x0^1; undiscounted N = 4 leaves at once (near-ties only later)
        assert leaves == (None if N < 4 else 0) and (jav == pytest.approx(0.2047, abs=1e-4)) == (N < 4)
        assert all(t > 0 for t in undetermined)
        assert r.determined_margin >= certified.TIE_TOLERANCE  # the steps without a near-tie, N = 4's too
    text = write_report(run, [study]).read_text()
    assert "Certified continuous closed loops" in text and "confirms the paper" in text
    assert "with `--certify-long` also linear N = 6 (900 s and 400,000 nodes per search)" in text
    assert "the paper's claim (i)" in text and "none at N = 3: the optimum waits" in text
    assert "it fails at N = 4: the certified MPC leaves x0^1" in text and "; stays at x0^1 |" in text
    rows = list(csv.DictReader(open(tmp_path / "tp_aap_certified.csv")))
    assert {(r["scheme"], r["N"], r["leaves_x0_at"]) for r in rows} >= {("undiscounted", "3", ""),
                                                                        ("undiscounted", "4", "0")}
    assert all(float(r["least_determined_margin"]) >= certified.TIE_TOLERANCE for r in rows)
    x03 = study.ss_checks["x0^3"]  # the paper's N = 27 loop from its printed start, its first 12 states: not N = 3's
    assert (x03.verdict, x03.decided_at, len(x03.steps), x03.periodic_from) == ("refuted", 3, 12, None)
    check = study.ss_checks["x0^2"]
    assert check.verdict == "confirmed" and (check.periodic_from, check.period) == (6, 6)
    # with the grid study's refined loops (quick: LDE N = 15, 18, 24, p*-step 13, undiscounted 9, 27) the disputes
    from finite_empc.paper.oscillator import oscillator_study

    text = write_report(run, [oscillator_study(run), study]).read_text()
    who = text[text.index("## Who was right"):]
    rows = {tuple(r.split(" | ")[:2]): r for r in who.splitlines() if r.startswith("| ")}
    # refined, not certified: the local loop waits at x0^1, the paper's leaves
    assert "| 5.630484 | - | 1.661858 | no certificate" in rows[("| undiscounted", "9")]
    # certified, no refined loop: the certificate refutes the paper alone
    assert "| - | 5.630484 (gap " in rows[("| linear", "2")]
    assert rows[("| linear", "2")].endswith("| not the paper: its loop is not the MPC's (no local loop here) |")
    assert "Fig. 'ss' from x0^2, certified (undiscounted N = 3" in text and "confirms the paper (trapped)" in text
    assert ("Fig. 'ss' from x0^3, certified (undiscounted N = 3, the paper's loop checked at its first 12 states): the "
            "certified MPC leaves the paper's loop at step 3") in text
    steps = list(csv.DictReader(open(tmp_path / "ss_certified_x02.csv")))
    assert [r["verdict"] for r in steps] == ["agrees"] * 6 and float(steps[0]["u1_certified"]) == -0.1


def test_quick_run_discount_study(quick_run):
    """The section beyond the paper: the motivating example's first optimal horizons (exact) and the growth rates."""
    rows = list(csv.DictReader(open(quick_run / "discounts_motivating.csv")))
    assert len(rows) == 10 * 50 and Fraction(rows[0]["excess"]) == Fraction(1, 4)  # linear N = 1 misses the orbit
    report = (quick_run / "REPORT.md").read_text()
    assert "| linear_flat(5) | 14 | 12 |" in report and "| linear | 2 | 1 |" in report
    growth = {(r["discount"], int(r["N"])): float(r["Jav_minus_lstar"]) for r in
              csv.DictReader(open(quick_run / "discounts_growth.csv"))}
    assert growth[("linear", 2)] == pytest.approx(0.1725321, rel=1e-6)  # Fig. 'conv_speed', N = 2
    assert growth[("mixture(linear, undiscounted, 1/2)", 20)] == pytest.approx(growth[("linear", 40)], rel=0.05)
    cont = list(csv.DictReader(open(quick_run / "discounts_oscillator_continuous.csv")))
    assert {r["discount"] for r in cont} == {"linear", "undiscounted", "power(2)", "flat_linear(5)", "linear_flat(5)"}


def test_certified_discounts_report(tmp_path, monkeypatch):
    """``paper --certify``'s discount loops on two short horizons: certified, with a table in the report."""
    pytest.importorskip("casadi")
    import finite_empc.paper.discounts as discounts
    from finite_empc.paper.report import write_report
    from finite_empc.paper.run import Run

    monkeypatch.setattr(discounts, "DISCOUNT_CERTIFIED_HORIZONS", range(2, 4))
    monkeypatch.setattr(discounts, "DISCOUNT_CONTINUOUS_FAMILIES", ("linear", "power:2"))
    run = Run(tmp_path, "quick", None)
    study = discounts.certified_discounts(run)
    c = study.certified
    assert c.discounts == ("linear", "power(2)") and len(c) == 4 and (c["worst_gap"] <= 1e-9).all()
    assert c.series("excess", "linear")[2] == pytest.approx(0.2047, abs=1e-4)  # the certified MPC stays at x0^1
    text = write_report(run, [study]).read_text()
    assert "certified discount loops" in text and "| power(2) |" in text
    assert (tmp_path / "discounts_oscillator_certified.csv").exists()


def test_quick_run_local_l_p(quick_run):
    """Fig. 'optimal_period_length': continuous local l^p at every period, below the grid, at the paper's l* at p* = 6."""
    rows = list(csv.DictReader(open(quick_run / "optimal_period_length.csv")))
    assert len(rows) == 24 and all(float(r["l_p_local"]) <= float(r["l_p_grid"]) + 1e-12 for r in rows)
    assert float(rows[5]["l_p_local"]) == pytest.approx(-0.2056157, abs=1e-7)
    # the proven storage bound holds for every period and is within 1e-9 of the 6-periodic orbit
    lower = float(rows[0]["l_p_lower_bound"])
    assert all(float(r["l_p_lower_bound"]) == lower <= float(r["l_p_local"]) for r in rows)
    assert float(rows[5]["l_p_local"]) - lower <= 1e-9
    report = (quick_run / "REPORT.md").read_text()
    assert "Continuous l^p for every p = 1..24" in report
    # p = 22: an exactly feasible 22-periodic orbit 2.4e-3 below the paper's l^22
    assert "p = 22: mean -0.0992175863" in report


def test_certified_report_says_why_a_fig_ss_check_is_undetermined():
    """The --certify run's Fig. 'ss' x0^2 check ended undetermined at step 5 (its optimum's search at its limit, gap
    0.10, while its tie margin held): the report names the reason and the steps that agree."""
    from finite_empc.continuous.verify import LoopCheck, StepCheck
    from finite_empc.paper.certified import CertifiedStudy, certified_section

    def step(k, certified, verdict):
        return StepCheck(k, np.zeros(2), np.zeros(2), -1.0, 1e-9 if certified else 0.1, certified, np.zeros(2), 0.0,
                         2e-6, True, verdict, 1, 1.0)

    steps = tuple(step(k, True, "agrees") for k in range(5)) + (step(5, False, "undetermined"),)
    check = LoopCheck(27, "undiscounted", np.tile([0.1, 0.0], (7, 1)), np.zeros((6, 2)), steps, 6, 6, "undetermined",
                      5, 1e-8)
    study = CertifiedStudy(l_star=-0.2, l_star_bound=-0.2, elapsed=1.0, ss_checks={"x0^2": check}, results={},
                           paper_tp={}, paper_aap={})
    diffs, text = certified_section(study)
    assert diffs[-1].endswith("undetermined at step 5 (its optimum not certified, gap 1.0e-01; every plan 0.001 from "
                              "the paper's input still costs more than a known one); the certified MPC applies the "
                              "paper's input at steps 0..4.")
    assert "5 of 6 steps certified" in text


def test_certified_report_on_a_fig_ss_loop_that_does_not_repeat():
    """From x0^3 the paper's loop never repeats: only its first states are checked, and the report says so, and that
    the printed loop starts elsewhere than the text's x0^3 = 2 x0^2 - x0^1."""
    from dataclasses import replace

    from finite_empc.continuous.verify import LoopCheck, StepCheck
    from finite_empc.paper.certified import CertifiedStudy, certified_section, paper_loop_start

    x0 = paper_loop_start("x0^3")
    assert x0 == pytest.approx([0.1 + 0.6 / np.pi, 0.3 / np.pi], abs=1e-15)
    steps = tuple(StepCheck(k, np.zeros(2), np.zeros(2), -1.0, 1e-9, True, np.zeros(2), 0.0, 2e-6, True, "agrees", 1,
                            1.0) for k in range(12))
    states = np.vstack([x0, np.zeros((12, 2))])
    check = LoopCheck(27, "undiscounted", states, np.zeros((12, 2)), steps, None, None, "confirmed", None, 1e-8)
    study = CertifiedStudy(l_star=-0.2, l_star_bound=-0.2, elapsed=1.0, ss_checks={"x0^3": check}, results={},
                           paper_tp={}, paper_aap={})
    diffs, _ = certified_section(study)
    assert diffs[-1] == (
        "Fig. 'ss' from x0^3, certified (undiscounted N = 27, the paper's loop checked at its first 12 states): "
        "the certified MPC applies the paper's input at each of the 12 states checked (the paper's loop does "
        "not repeat; later states not checked): confirms the paper there (finds the optimal orbit); the paper's "
        "printed loop starts at (0.2909859, 0.0954930), 4.5e-03 from x0^3 = (0.2954930, 0.0954930) of the text.")
    # as measured (session 16): near-ties at steps 3 and 9, every certified first input the paper's to 1.2e-7: the
    # paper's loop is an MPC loop there (consistent), not proven the only one
    tie = {3: 6.2e-7, 9: 2.7e-8}
    steps = tuple(replace(s, distance=1.2e-7 if s.step == 3 else 0.0, margin=tie.get(s.step, 2e-6),
                             determined=s.step not in tie, verdict="near-tie" if s.step in tie else "agrees")
                  for s in steps)
    study = CertifiedStudy(l_star=-0.2, l_star_bound=-0.2, elapsed=1.0, results={}, paper_tp={}, paper_aap={},
                           ss_checks={"x0^3": replace(check, steps=steps, verdict="consistent")})
    diffs, text = certified_section(study)
    assert ("12 states): the paper's input starts a certified optimal plan at each of the 12 states checked (the "
            "paper's loop does not repeat; later states not checked): the paper's loop is an MPC loop there (finds the "
            "optimal orbit), not proven the only one: near-ties at steps 3, 9 (the proven margins of plans 0.001 away "
            "only 6.2e-07, 2.7e-08), where an MPC with another tie-break may leave it; at all 12 states the certified "
            "optimum's first input is the paper's to 1.2e-07: confirms the paper; the paper's printed loop starts") in \
        diffs[-1]
    assert "consistent: the candidate's input starts a certified optimal plan at every step of the 12 given; near-ties " \
           "at steps 3, 9" in text


def test_certify_long_adds_the_long_periods_with_their_own_time_limit():
    """--certify-long also certifies l^15 and l^20, which need more than the 240 s and 100,000 nodes of the other
    periods."""
    from finite_empc.paper.oscillator import PERIOD_LIMITS, PERIOD_TIME_LIMIT
    from finite_empc.paper.run import CERTIFY_LONG_PERIODS, CERTIFY_PERIODS, certified_periods

    assert certified_periods(False) == CERTIFY_PERIODS and 15 not in CERTIFY_PERIODS
    assert certified_periods(True) == tuple(range(1, 21)) and CERTIFY_LONG_PERIODS == (15, 20)
    assert PERIOD_LIMITS[15][0] > PERIOD_TIME_LIMIT and PERIOD_LIMITS[15][1] > 100_000  # 100,000 nodes: gap 3.8e-4
    assert PERIOD_LIMITS[20][0] > 1108 and PERIOD_LIMITS[20][1] > 352_005  # certified there in session 17


def test_certify_long_needs_certify(tmp_path):
    from finite_empc.cli import _parser
    from finite_empc.paper import reproduce

    with pytest.raises(ValueError, match="certify_long=True needs certify=True"):
        reproduce(tmp_path, certify_long=True)
    args = _parser().parse_args(["paper", "--out", str(tmp_path), "--certify-long"])
    assert args.certify_long and not args.certify  # the CLI turns --certify-long into both
