"""Test-session settings shared by every test module and notebook.

The test problems are tiny (a few dozen state-actions, 2x100 MLPs); on a 2-core machine
multi-threaded BLAS and torch intra-op threads only add contention (measured: the regularized-OT
tests run 24.5 s with default OpenBLAS threads vs 10.7 s with one). This must run before numpy is
imported, hence a root conftest. Users' own runs are unaffected.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
