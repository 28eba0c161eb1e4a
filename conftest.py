"""Test-session settings shared by every test module and notebook.

The test problems are tiny (a few dozen state-actions, 2x100 MLPs); on a 2-core machine
multi-threaded BLAS and torch intra-op threads only add contention (measured: the regularized-OT
tests run 24.5 s with default OpenBLAS threads vs 10.7 s with one). This must run before numpy is
imported, hence a root conftest. Users' own runs are unaffected.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# Hypothesis: one fixed example sequence per test (derandomize), so that a run is reproducible
# and CI cannot fail on a draw no earlier run made. Explore new draws locally with
# `python -m pytest --hypothesis-profile=explore` (random seeds, more examples).
try:
    from hypothesis import settings as _hyp_settings
except ImportError:  # the test extra is not installed: nothing to configure
    pass
else:
    _hyp_settings.register_profile("repro", derandomize=True, print_blob=True)
    _hyp_settings.register_profile("explore", derandomize=False, max_examples=500)
    _hyp_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repro"))
