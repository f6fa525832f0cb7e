"""The gyroscope's bias from a still stretch at the start of a recording: :func:`still_gyr_bias`.

What ``coahrs.estimate(..., initial_gyr_bias_dps="still")`` starts the extended variant from: a
sensor held still reads its bias (plus noise) on the gyroscope, so the mean over the first still
stretch is the bias, known from the first sample on instead of learned over the rest detector's
seconds (and, where the recording has no later rest, instead of the slow in-motion learning).
"""

from __future__ import annotations

import numpy as np

from .arguments import positive

__all__ = ["still_gyr_bias"]


def still_gyr_bias(gyr, acc, *, rate_hz, search_s=10.0, min_still_s=1.0, gyr_spread_dps=2.0, acc_spread=0.025):
    """The mean rate (rad/s, sensor axes) over the first still stretch of a recording.

    Still: over a window of ``min_still_s`` every gyroscope axis varies by at most
    ``gyr_spread_dps`` (standard deviation; the rest detector's 2 °/s, above the white noise of
    MEMS gyros at 100 Hz: 0.1-0.5 °/s) and every accelerometer axis by at most ``acc_spread`` of
    ``‖a‖`` (the rest detector's 0.025 g). The first such window within the first ``search_s``
    seconds is grown while the stretch stays still, and its mean rate returned.

    Parameters
    ----------
    gyr, acc : array_like (N, 3)
        Rates (rad/s) and specific force (any unit).
    rate_hz : float
    search_s, min_still_s, gyr_spread_dps, acc_spread : float

    Returns
    -------
    ndarray (3,)
        The bias (rad/s).

    Raises
    ------
    ValueError
        No still stretch that long in the first ``search_s`` seconds (the message says how still
        the stillest window was).
    """
    g = np.asarray(gyr, dtype=float)
    a = np.asarray(acc, dtype=float)
    rate = positive("rate_hz", rate_hz)
    n_win = max(int(round(positive("min_still_s", min_still_s) * rate)), 2)
    n_search = int(round(positive("search_s", search_s) * rate))
    spread_g = np.deg2rad(positive("gyr_spread_dps", gyr_spread_dps))
    spread_a = positive("acc_spread", acc_spread)
    if g.ndim != 2 or g.shape[1] != 3 or a.shape != g.shape:
        raise ValueError(f"gyr and acc must be (N, 3) arrays of one length, got shapes {g.shape} and {a.shape}")
    step = max(n_win // 4, 1)

    def still(lo, hi):
        wg, wa = g[lo:hi], a[lo:hi]
        if not (np.all(np.isfinite(wg)) and np.all(np.isfinite(wa))):
            return False, np.inf
        norm = float(np.median(np.linalg.norm(wa, axis=1)))
        sg = float(np.max(np.std(wg, axis=0)))
        sa = float(np.max(np.std(wa, axis=0))) / norm if norm > 0 else np.inf
        return sg <= spread_g and sa <= spread_a, max(sg / spread_g, sa / spread_a)

    best = np.inf
    for lo in range(0, max(min(n_search, g.shape[0]) - n_win + 1, 0), step):
        ok, score = still(lo, lo + n_win)
        best = min(best, score)
        if ok:
            hi = lo + n_win
            while hi + step <= g.shape[0] and still(hi + step - n_win, hi + step)[0]:
                hi += step
            return np.mean(g[lo:hi], axis=0)
    how = "no window of the data" if not np.isfinite(best) else f"the stillest moved {best:.1f} times as much as allowed"
    raise ValueError(f"no still stretch of {min_still_s:g} s in the first {search_s:g} s ({how}; "
                     f"gyr_spread_dps={gyr_spread_dps:g}, acc_spread={acc_spread:g}): give the bias in deg/s, "
                     f"or None to learn it")
