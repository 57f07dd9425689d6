"""umevo's core: the simulator, the organiser, the GA and the study's computation.

Importing it points numba's on-disk cache at a folder for this version of core's source
(`core.jit_cache`), before any of its kernels compiles.
"""

from core.jit_cache import use_versioned_cache

use_versioned_cache()
