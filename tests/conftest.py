"""Test configuration: single-threaded BLAS before NumPy loads, so that parallel test runs on a
shared machine do not oversubscribe its cores (the library itself limits BLAS threads only
around the GP's fit and ask: qsatnet.search.gp.single_blas_thread)."""

import os

for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

# A shell starts a background job with SIGINT ignored, and children inherit that: the tests that
# press Ctrl-C on a qsatnet process would then see it ignored. Catching SIGINT here (Python's own
# handler) makes every child start with the default disposition, as under a terminal.
import signal  # noqa: E402

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
