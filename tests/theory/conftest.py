"""``tests/theory``: the tests of :mod:`finite_empc.theory`, one file per module.

``tests/`` (for ``brute_force``) and this folder (for ``theory_cases``) on
``sys.path`` whichever way pytest is started.
"""

import sys
from pathlib import Path

for _path in (Path(__file__).resolve().parent, Path(__file__).resolve().parent.parent):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))
