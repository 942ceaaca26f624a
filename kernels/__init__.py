"""Warp kernels and functions of warpcrack (installed as ``warpcrack.kernels``).

Only ``@wp.kernel``, ``@wp.func``, ``@wp.struct`` and constants live here; the launchers are in ``warpcrack``.
Every module sets its own options (``MODULE_OPTIONS``), never Warp's global configuration:

* ``enable_backward`` off: nothing here is differentiated.
* ``-ffp-contract=fast`` on the CPU: a·b + c becomes one fused multiply-add, as nvcc does by default on CUDA. The
  hex8R element force runs ~25 % faster on x86 (measured on the 20 000-element beam of
  ``benchmarks/throughput.py``), rounding once instead of twice; NaN and Inf propagate as before (unlike
  ``-ffast-math``, which the divergence guard could not live with). The flags extend Warp's CPU defaults as set
  when this package is imported.
"""

import warp as wp

CPU_COMPILER_FLAGS = (wp.config.cpu_compiler_flags or "-march=native") + " -ffp-contract=fast"
MODULE_OPTIONS = {"enable_backward": False, "cpu_compiler_flags": CPU_COMPILER_FLAGS}
