"""qsatnet: constellations of entangled-photon satellites for a global quantum network.

>>> from qsatnet import Scenario, simulate
>>> result = simulate(Scenario())          # the reference scenario   # doctest: +SKIP
>>> result.rate_epr_per_s                                              # doctest: +SKIP
"""

__version__ = "0.1.0"
__all__ = ["OrbitPlane", "Scenario", "SimulationResult", "simulate", "QsatnetError", "__version__"]


def __getattr__(name):
    # Lazy so that `import qsatnet` (and the CLI's --help) does not pay for numba.
    if name in ("Scenario", "OrbitPlane"):
        from qsatnet import scenario

        return getattr(scenario, name)
    if name in ("simulate", "SimulationResult"):
        from qsatnet import simulate as _sim

        return getattr(_sim, name)
    if name == "QsatnetError":
        from qsatnet.errors import QsatnetError

        return QsatnetError
    raise AttributeError(f"module 'qsatnet' has no attribute {name!r}")
