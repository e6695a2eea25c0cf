"""Continuous systems: the model written once, its grids, local and certified solves.

The home of the paper's continuous examples (Example 'Harmonic oscillator',
Example 'Economic growth'). Filled in stages; see ``docs/design.md``.
"""
