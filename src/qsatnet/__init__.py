"""qsatnet: constellations of entangled-photon satellites for a global quantum network.

>>> from qsatnet import Scenario, simulate
>>> result = simulate(Scenario())          # the reference scenario   # doctest: +SKIP
>>> result.rate_epr_per_s                                              # doctest: +SKIP
"""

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
