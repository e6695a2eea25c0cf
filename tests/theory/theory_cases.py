"""Shared data of the tests in ``tests/theory`` (not a test module).

Property tests run over :func:`finite_empc.strategies.dissipative_systems`
(a planted minimal optimal orbit, storage and margin), exact arithmetic.
"""

import os
from fractions import Fraction

from hypothesis import HealthCheck, settings

from finite_empc.strategies import PlantedOrbit, dissipative_systems

# THEORY_EXAMPLES=200 for a longer run (default keeps each file well under 60 s)
SETTINGS = settings(max_examples=int(os.environ.get("THEORY_EXAMPLES", "15")), deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
SYSTEMS = dissipative_systems(max_states=5, max_out_degree=3)
H = 16  # horizons 1..H in the property tests

# The motivating example: Pi* = ((0, 1), (1, 0)), l* = 3/4; lambda = (0, 0, -3/4) makes l~ >= 0 (margin 1/4).
MOTIV_ORBIT = PlantedOrbit((0, 1), (1, 0), (2, 3), Fraction(3, 4), 2, True)
MOTIV_STORAGE = {-1: 0, 0: 0, 1: Fraction(-3, 4)}


def shown(ex):
    """A drawn example as text, for assertion messages."""
    return f"system transitions: {ex.system.transitions!r}, orbit: {ex.orbit!r}"
