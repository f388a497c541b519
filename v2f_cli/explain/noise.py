"""Whether a difference between two evaluated policies is larger than the evaluation noise.

Each policy is replayed for n deterministic episodes; their mean return has a
standard error ``s / sqrt(n)`` (``s`` the sample standard deviation, ddof 1).
The two evaluations are independent samples (the episodes share seeds, but
different policies reach different states, so nothing pairs them), so the
standard error of the difference of means is ``sqrt(se_a**2 + se_b**2)``. A
difference is *within the noise* when its size is below ``NOISE_Z`` times that:
about a 95% two-sided band under a normal approximation. With one episode
there is no spread to measure, and the noise is reported as unknown (None).
"""

from __future__ import annotations

import numpy as np

#: Standard errors a difference must exceed to count as a real difference.
NOISE_Z = 2.0


def standard_error(samples) -> np.ndarray | None:
    """Per column of ``samples`` (n, ...): the standard error of the mean; None if n < 2."""
    x = np.asarray(samples, dtype=float)
    if x.shape[0] < 2:
        return None
    return x.std(axis=0, ddof=1) / np.sqrt(x.shape[0])


def difference_noise(a, b) -> np.ndarray | None:
    """``NOISE_Z`` standard errors of mean(a) - mean(b); None where either has one sample."""
    se_a, se_b = standard_error(a), standard_error(b)
    if se_a is None or se_b is None:
        return None
    return NOISE_Z * np.sqrt(se_a**2 + se_b**2)
