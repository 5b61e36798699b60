"""Time tables carried in a law's gains array: where time ``t`` falls. Private.

:class:`planarm.controllers.TVLQR` (its gain table ``K_k``) and
:class:`planarm.learning.LearnedFeedforward` (its feedforward torques ``u_k``) carry a
table sampled at ``t_k = k dt``, ``k = 0 .. N-1``, and interpolate it linearly:
``x(t) = (1 - f) x_k0 + f x_k1``. :func:`interval` is that lookup, inlined (numba
IR) into the law, which allocates nothing.

numba's on-disk cache does not notice that an inlined callee changed: after editing
this file, clear ``_kernels/__pycache__`` and ``controllers/__pycache__``' ``*.nb[ic]``
(or touch the laws' files).
"""

from __future__ import annotations

import numba as nb
import numpy as np

_inline = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, inline="always")


@_inline
def interval(t, dt, count, snap):
    """``(k0, k1, f)``: the samples around ``t`` and the weight of ``k1`` in ``[0, 1)``.

    ``s = t / dt``; before the first sample ``(0, min(1, N-1), 0)``, from the last one on
    ``(N-1, N-1, 0)``, else ``k0 = floor(s + snap)``, ``k1 = min(k0 + 1, N-1)``,
    ``f = max(0, s - k0)``. ``snap`` (0 or a small positive number) lets a time a
    rounding error short of a sample (a control tick ``i dt`` computed as a sum) fall on
    that sample, not on the interval before it; ``f`` is then 0, never negative.

    Parameters
    ----------
    t : float
        Time [s].
    dt : float
        Sample period [s], > 0.
    count : int
        The number of samples ``N``, >= 1.
    snap : float
        Tolerance, in samples, below a sample that still counts as on it.
    """
    last = count - 1
    s = t / dt
    if s <= 0.0:
        k0, f = 0, 0.0
    elif s >= last:
        k0, f = last, 0.0
    else:
        k0 = int(np.floor(s + snap))
        f = max(0.0, s - k0)
    return k0, min(k0 + 1, last), f
