"""The paper's examples as systems.

* :func:`motivating_example`: Example 'Motivating example' (Müller and Grüne's
  Example 4), exact.
"""

from __future__ import annotations

from fractions import Fraction

from .system import FiniteSystem

__all__ = ["motivating_example"]


def motivating_example(eps=Fraction(1, 2)) -> FiniteSystem:
    """The motivating example: ``x+ = u`` on ``{-1, 0, 1}``.

    Transitions, in this order (the first-listed rule decides the tie at
    ``x = -1`` for ``N = 1``): ``(-1, -1)`` cost 1, ``(-1, 0)`` cost 1,
    ``(0, 1)`` cost 0, ``(1, 0)`` cost ``1 + eps``. The optimal orbit is
    ``((0, 1), (1, 0))`` with ``l* = (1 + eps)/2`` (``3/4`` for the paper's
    ``eps = 1/2``).

    Parameters
    ----------
    eps : int, Fraction or float
        The paper uses ``eps = 1/2``; a float gives a float-mode system.

    Examples
    --------
    >>> motivating_example().transitions
    [(-1, -1, -1, Fraction(1, 1)), (-1, 0, 0, Fraction(1, 1)), (0, 1, 1, Fraction(0, 1)), (1, 0, 0, Fraction(3, 2))]
    """
    return FiniteSystem.from_transitions([(-1, -1, -1, 1), (-1, 0, 0, 1), (0, 1, 1, 0), (1, 0, 0, 1 + eps)])
