"""The motivating example (Example 'Motivating example'), Fig. 'fig_motiv_exmp' exactly."""

from fractions import Fraction

from finite_empc import solve
from finite_empc.models import motivating_example
from finite_empc.paper import motivating_comparison


def test_fig_motiv_exmp_matches_paper_to_print_precision():
    rows = motivating_comparison()
    assert [r.N for r in rows] == list(range(1, 51))
    for r in rows:
        assert isinstance(r.linear, Fraction) and isinstance(r.undiscounted, Fraction)
        assert abs(float(r.linear) - r.paper_linear) < 1e-11, r
        assert float(r.undiscounted) == r.paper_undiscounted, r


def test_fig_motiv_exmp_closed_form():
    # odd N: -(N-1)/(4N); even N: -(N+2)/(4N); undiscounted: 1/2 for odd N >= 3, -1 for even N
    for r in motivating_comparison():
        N = r.N
        assert r.linear == (Fraction(-(N - 1), 4 * N) if N % 2 else Fraction(-(N + 2), 4 * N))
        assert r.undiscounted == (0 if N == 1 else Fraction(1, 2) if N % 2 else -1)


def test_first_inputs_linear_goes_to_orbit_undiscounted_waits_for_odd_n():
    system = motivating_example()
    lin = solve(system, 30, "linear")
    und = solve(system, 30, "undiscounted")
    assert lin.first_inputs(-1, 1) == {-1, 0}  # the N = 1 tie
    for n in range(2, 31):
        assert lin.first_inputs(-1, n) == {0}
        assert und.first_inputs(-1, n) == ({0} if n % 2 == 0 else {-1})
