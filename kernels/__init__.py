"""Warp kernels and functions of warpcrack (installed as ``warpcrack.kernels``).

Only ``@wp.kernel``, ``@wp.func``, ``@wp.struct`` and constants live here; the launchers are in ``warpcrack``.
Every module sets its own options (``MODULE_OPTIONS``), never Warp's global configuration:

* ``enable_backward`` off: nothing here is differentiated.
* ``-ffp-contract=fast`` on the CPU: a·b + c becomes one fused multiply-add, as nvcc does by default on CUDA. The
  hex8R element force runs ~25 % faster on x86 (measured on the 20 000-element beam of
  ``benchmarks/throughput.py``), rounding once instead of twice; NaN and Inf propagate as before (unlike
  ``-ffast-math``, which the divergence guard could not live with). The flags extend Warp's CPU defaults as set
  when this package is imported.
* LLVM's SLP vectorizer at its own recursion depth (12), not the 4 Warp's defaults set: the element kernels'
  3-component and 4-row statements form trees deeper than 4, which the limit left scalar. Measured on this
  project's CPU (2-core Xeon, Warp 1.20.1; benchmarks/results/2026-12-16-round4/): the hex8R force launch
  42.7 → 29.5 ns per element, hex8R finite 73.7 → 48.8, tet4 finite 48.2 → 38.9, hex8I corotational 163 → 151;
  whole steps of the 1e5-element hex8R beam 1.97e7 → 2.61e7 element-updates/s; the headline delamination scene
  with contact 17.9 → 14.8 s. Compile time unchanged (the headline's modules from an empty cache: 9.4 → 8.7 s).
  The packed code fuses multiply-adds in other places than the scalar code, so some results change at float32
  round-off (the hex8R force by ≤ 2e-7 of its largest value); the stored-stiffness force, whose product is packed
  by hand (``stored_stiffness.stiffness_product``), is unchanged. LLVM options are process-wide, but a module
  compiled after one with other options gets the same object code as on its own (checked).
"""

import warp as wp

SLP_DEPTH_LIMIT = "-mllvm=-slp-recursion-max-depth=4"  # in Warp's default flags; dropped (below)
CPU_COMPILER_FLAGS = " ".join(f for f in (wp.config.cpu_compiler_flags or "-march=native").split()
                              if f != SLP_DEPTH_LIMIT) + " -ffp-contract=fast"
MODULE_OPTIONS = {"enable_backward": False, "cpu_compiler_flags": CPU_COMPILER_FLAGS}
