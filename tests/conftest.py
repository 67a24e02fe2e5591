"""Test configuration: single-threaded BLAS before NumPy loads (as ``import qsatnet`` sets it)."""

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
