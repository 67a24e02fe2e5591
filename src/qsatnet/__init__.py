"""qsatnet: constellations of entangled-photon satellites for a global quantum network.

>>> from qsatnet import Scenario, simulate
>>> result = simulate(Scenario())          # the reference scenario   # doctest: +SKIP
>>> result.rate_epr_per_s                                              # doctest: +SKIP
"""

import os as _os

# The GP's matrices are small: BLAS threads only contend with the simulator's worker processes
# (a 30-step BO run was 20x slower with two threads on a busy 2-core machine). Set before NumPy
# loads; an explicit user setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
__all__ = ["OrbitPlane", "Scenario", "SimulationResult", "simulate", "QsatnetError", "__version__"]


_LAZY = {
    "Scenario": "qsatnet.scenario",
    "OrbitPlane": "qsatnet.scenario",
    "simulate": "qsatnet.simulation",
    "SimulationResult": "qsatnet.simulation",
    "QsatnetError": "qsatnet.errors",
}


def __getattr__(name):
    # Lazy so that `import qsatnet` (and the CLI's --help) does not pay for numba.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'qsatnet' has no attribute {name!r}")
