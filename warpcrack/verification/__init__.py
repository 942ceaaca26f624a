"""Verification problems with closed-form answers, one module per problem, shared by the examples that run them,
the benchmarks that stress them and the tests that check them.

- ``bar_impact``: the elastic bar striking a rigid wall (VERIFICATION rung 14; ``examples/bar_impact.py``).
"""
