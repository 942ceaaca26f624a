"""Warp kernels and functions of warpcrack (installed as ``warpcrack.kernels``).

Only ``@wp.kernel``, ``@wp.func``, ``@wp.struct`` and constants live here; the launchers are in ``warpcrack``.
Every module switches off the backward pass for itself (``enable_backward``), never globally.
"""
