"""Expression backends: the functions a continuous model is written with.

A :class:`~finite_empc.continuous.model.ContinuousModel` writes its dynamics
``f(x, u, ops)``, its stage cost ``cost(x, u, ops)`` and its admissibility
test ``admissible(x, u, ops)`` once, with Python's arithmetic operators and the
functions of an *ops* namespace. The same code then evaluates

* on numpy arrays (:data:`NUMPY_OPS`, vectorised over many points: to build
  grids, simulate, check), and
* on CasADi symbols (:data:`CASADI_OPS`, for the local NLP with exact
  derivatives of :mod:`finite_empc.continuous.local`).

**Component-first convention.** ``x[j]`` is the ``j``-th component of the
state: a CasADi scalar symbol, or for numpy an array over all points (the model
receives the transpose of an ``(n, dim)`` array, shape ``(dim, n)``).
``ops.mtimes(A, x)`` is a matrix-vector product in both backends, and a model
returns its next state with ``ops.vertcat(c0, c1, ...)`` (or as
``ops.mtimes(A, x) + ops.mtimes(B, u)``). A later SCIP backend only has to
provide the same names over lists of SCIP expressions.

Every backend offers: ``log``, ``exp``, ``cos``, ``sin``, ``sqrt``,
``power(a, b)``, ``fabs``, ``mtimes(A, v)`` (``A`` a constant matrix),
``vertcat(*components)`` and ``name`` (``"numpy"``, ``"casadi"``).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

__all__ = ["NUMPY_OPS", "CASADI_OPS", "casadi_ops", "require_casadi"]


def _np_vertcat(*components):
    try:  # components of one shape (the usual case): one call
        return np.array(components, dtype=float)
    except ValueError:  # a constant next to arrays: broadcast
        return np.stack(np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in components]))


def _np_mtimes(A, v):
    return np.asarray(A, dtype=float) @ np.asarray(v, dtype=float)


#: The numpy backend: elementwise functions of numpy (vectorised over points).
NUMPY_OPS = SimpleNamespace(
    name="numpy",
    log=np.log,
    exp=np.exp,
    cos=np.cos,
    sin=np.sin,
    sqrt=np.sqrt,
    fabs=np.abs,
    power=np.power,
    mtimes=_np_mtimes,
    vertcat=_np_vertcat,
)

_CASADI = None


def require_casadi():
    """Import and return the ``casadi`` module, with an installation hint if it is missing.

    Raises
    ------
    ImportError
        If CasADi is not installed.
    """
    try:
        import casadi
    except ImportError:  # pragma: no cover - casadi is installed with the refine extra
        raise ImportError("the continuous local solver needs CasADi (with IPOPT): "
                          "pip install 'finite_empc[refine]'") from None
    return casadi


def casadi_ops() -> SimpleNamespace:
    """The CasADi backend (built on first use, so importing this module never needs CasADi).

    Raises
    ------
    ImportError
        If CasADi is not installed (``pip install 'finite_empc[refine]'``).
    """
    global _CASADI
    if _CASADI is None:
        ca = require_casadi()
        _CASADI = SimpleNamespace(
            name="casadi",
            log=ca.log,
            exp=ca.exp,
            cos=ca.cos,
            sin=ca.sin,
            sqrt=ca.sqrt,
            fabs=ca.fabs,
            power=ca.power,
            mtimes=lambda A, v: ca.mtimes(ca.DM(np.asarray(A, dtype=float)), v),
            vertcat=ca.vertcat,
        )
    return _CASADI


class _LazyCasadiOps:
    """Attribute access builds :func:`casadi_ops` on first use (``CASADI_OPS.log`` etc.)."""

    def __getattr__(self, item):
        if item.startswith("__"):  # introspection (doctest, copy, pickle) must not import CasADi
            raise AttributeError(item)
        return getattr(casadi_ops(), item)

    def __repr__(self):
        return "CASADI_OPS"


#: The CasADi backend, imported lazily on first attribute access.
CASADI_OPS = _LazyCasadiOps()
