"""qsatnet: constellations of entangled-photon satellites for a global quantum network."""

__version__ = "0.1.0"
