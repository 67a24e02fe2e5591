"""Test configuration: single-threaded BLAS before NumPy loads, so that parallel test runs on a
shared machine do not oversubscribe its cores (the library itself limits BLAS threads only
around the GP's fit and ask: qsatnet.search.gp.single_blas_thread)."""

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
