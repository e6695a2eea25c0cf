"""Test configuration: hypothesis profiles.

``ci`` (selected when the environment variable ``CI`` is set, as in
``.ci/run``): derandomised, no deadline, so a slow machine cannot fail a run.
``dev`` (default): random, no deadline. Choose with ``HYPOTHESIS_PROFILE``.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))
