"""Dose matching: the reference gains that make the plan's running dose follow the road's.

The MPC's trade-offs (the track's edges, the speed floor, the steering limits, its own turning
and speed keeping) make a plan that tracks the reference itself miss the road's MSDV, and miss
it differently per frequency: on the real drive literal tracking lost 14 % of the dose, and the
slow longitudinal band (0.0625 Hz, long accelerations the speed range of the track cannot hold)
more than the others.  :class:`DoseGain` (``dose_bands: false``) scales the tracked ``ax``
and ``ay`` while the plan is made, one gain per axis, so that the plan's running dose meets
the road's a minute ahead (its docstring).  :class:`BandDoseGain` (``reference.dose_bands:
true``, the default) does the same per axis and per octave band of :mod:`motion_sickness.fidelity`
(0.0625, 0.125, 0.25, 0.5 and 1 Hz; the lowest band takes everything below it, the highest
everything above), as follows.

The reference is split into its bands once, zero-phase (an FFT of the whole reference, each
frequency to exactly one band, so the bands add up to the reference).  All energies are
Wf-weighted (``a_w^2`` summed over plan points), per band as the fidelity report measures them
(the periodogram of the record so far, Parseval).  Once a second, per axis and band, the gain is
chosen so that the plan's cumulative dose meets the road's ``horizon_s`` ahead:

``g^2 = (E_road(k + H) - E_plan(k)) / (T^2 E_ref(k .. k + H))``

``T^2`` is how much of what it was asked the planner delivered lately: the band energy of the
plan over the last ``memory_s`` divided by that of the command it was given (both through the
same Hann window).  A plan behind the road's dose is asked for more until it has caught up; one
ahead of it (the MPC's own motion while the road is quiet, e.g. on a motorway) for less.  So the
running dose, the dose per band and the total follow the road's.  A band that holds less than
:data:`MIN_BAND_SHARE` of the axis' dose ahead takes the axis' broadband gain (the same rule on
the sum of the bands): its own estimate would be noise.  Every gain is 1 during the warm-up and
stays in ``[1 / gain_max, gain_max]``, and changes by at most :data:`GAIN_RATE_PER_S` a
second.
"""

from __future__ import annotations

import math

import numpy as np

from motion_sickness import FidelitySettings, band_energy, design_sos

#: A band below this share of the axis' reference dose ahead takes the broadband gain.
MIN_BAND_SHARE = 0.05
#: A gain changes by at most this factor per second (``1 + rate``): it follows the dose's
#: trend, not the noise of a short window's estimate.
GAIN_RATE_PER_S = 0.02


def band_split(x: np.ndarray, fs: float, edges_hz: np.ndarray) -> np.ndarray:
    """Return ``x`` split zero-phase into ``len(edges) + 1`` bands that add up to ``x``.

    Shape ``(bands, len(x))``; band ``b`` holds the frequencies ``edges[b-1] <= f < edges[b]``
    of the FFT of the whole record (the first from 0, the last to Nyquist).
    """
    x = np.asarray(x, dtype=float)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), d=1.0 / fs)
    idx = np.searchsorted(np.asarray(edges_hz), f, side='right')
    out = np.zeros((len(edges_hz) + 1, len(x)))
    for b in range(len(edges_hz) + 1):
        out[b] = np.fft.irfft(np.where(idx == b, spec, 0.0), len(x))
    return out


class DoseGain:
    """The per-axis (broadband) gain that makes the plan's running MSDV follow the road's.

    All energies are Wf-weighted (``a_w^2`` summed over plan points).  The road's (unfiltered)
    and the tracked reference's are known for the whole drive in advance; the plan's is known
    for the points planned so far, ``E_plan(k)``.  Once a second the gain is chosen so that the
    plan's cumulative dose meets the road's ``horizon_s`` ahead:

    ``g^2 = (E_road(k + H) - E_plan(k)) / (T^2 E_ref(k .. k + H))``

    where ``T^2 = E_plan / E_cmd`` is how much of what it was asked (the reference times the
    gain it was given) the planner delivered lately (sums forgotten with the time constant
    ``memory_s``).  A plan that fell behind the road's dose (the track's speed floor, its
    edges) is asked for more until it has caught up; one ahead of it (the MPC's own turning
    and speed keeping while the road is quiet, e.g. on a motorway) for less.  So the running
    dose, not only the total, follows the road's.  The gain is 1 during the warm-up and stays
    in ``[1 / gain_max, gain_max]``.

    :param road: the road's ``(ax, ay)`` on the plan grid (unfiltered) [m/s^2].
    :param tracked: the reference the MPC tracks, ``(ax, ay)`` [m/s^2].
    :param ts_s: plan step [s].
    :param gain_max: bound of the gains.
    :param warmup_s: planned time before the gains adapt [s].
    :param enabled: ``False``: the gains stay 1.
    :param horizon_s: how far ahead the plan's dose is to meet the road's [s].
    :param memory_s: time constant of the delivered share ``T^2`` [s].
    :param ay_max: the gain boosts ``a_y`` nowhere above this (:func:`limit_boost`) [m/s^2].
    """

    def __init__(self, road: tuple[np.ndarray, np.ndarray],
                 tracked: tuple[np.ndarray, np.ndarray], ts_s: float, gain_max: float = 1.5,
                 warmup_s: float = 20.0, enabled: bool = True, horizon_s: float = 60.0,
                 memory_s: float = 60.0, ay_max: float = math.inf) -> None:
        self.enabled = enabled
        self.ay_max = ay_max
        self.gain = [1.0, 1.0]
        self._lo, self._hi = 1.0 / gain_max, gain_max
        self._warmup = int(round(warmup_s / ts_s))
        self._horizon = max(1, int(round(horizon_s / ts_s)))
        self._memory_s = memory_s
        self._ts = ts_s
        self._sos = design_sos('wf', 1.0 / ts_s)
        self._every = max(1, int(round(1.0 / ts_s)))  # adapt once a second
        self._tracked = tracked
        self._road = [np.cumsum(self._energy(x)) for x in road]
        self._ref_e = [self._energy(x) for x in tracked]
        self._ref = [np.concatenate([[0.0], np.cumsum(e)]) for e in self._ref_e]
        self._zi: list[np.ndarray | None] = [None, None]
        self._plan = [0.0, 0.0]  # cumulative
        self._recent = [[0.0, 0.0], [0.0, 0.0]]  # per axis: forgotten sums of plan, command
        self._done = 0

    def command(self, k: int, n: int) -> np.ndarray:
        """Return the gained reference ``2 x (n + 1)`` from step ``k`` (zero past the end)."""
        out = np.zeros((2, n + 1))
        m = max(0, min(n + 1, len(self._tracked[0]) - k))
        for i in range(2):
            out[i, :m] = self._tracked[i][k:k + m] * self.gain[i]
        if self.ay_max < math.inf:  # a pilot's plan (no cap otherwise: nothing to do)
            out[1, :m] = limit_boost(self._tracked[1][k:k + m], out[1, :m], self.ay_max)
        return out

    def _energy(self, x: np.ndarray) -> np.ndarray:
        from scipy import signal

        w = signal.sosfilt(self._sos, x, zi=signal.sosfilt_zi(self._sos) * x[0])[0]
        return w * w

    def update(self, k: int, plan_x: np.ndarray, plan_y: np.ndarray) -> None:
        """Take the plan's points ``[.., k)`` (final by now) into account and adapt.

        Does nothing until a second of new points is there.
        """
        from scipy import signal

        if not self.enabled or k < self._done + self._every:
            return
        forget = math.exp(-(k - self._done) * self._ts / self._memory_s)
        for i, x in enumerate((plan_x, plan_y)):
            seg = x[self._done:k]
            if self._zi[i] is None:
                self._zi[i] = signal.sosfilt_zi(self._sos) * seg[0]
            w, self._zi[i] = signal.sosfilt(self._sos, seg, zi=self._zi[i])
            e_plan = float(np.dot(w, w))
            e_cmd = self.gain[i] ** 2 * float(self._ref_e[i][self._done:k].sum())
            self._plan[i] += e_plan
            rec = self._recent[i]
            rec[0], rec[1] = rec[0] * forget + e_plan, rec[1] * forget + e_cmd
        self._done = k
        if k < self._warmup:
            return
        for i in range(2):
            self._adapt(i, k)

    def _adapt(self, i: int, k: int) -> None:
        """Set axis ``i``'s gain so the plan's dose meets the road's ``horizon`` ahead."""
        plan_recent, cmd_recent = self._recent[i]
        n = len(self._road[i])
        end = min(k + self._horizon, n)
        ahead = float(self._ref[i][end] - self._ref[i][min(k, n)])
        if plan_recent <= 1e-12 or cmd_recent <= 1e-12 or ahead <= 1e-12:
            return
        need = float(self._road[i][end - 1]) - self._plan[i]
        transfer2 = plan_recent / cmd_recent
        g = math.sqrt(need / (transfer2 * ahead)) if need > 0 else self._lo
        self.gain[i] = min(self._hi, max(self._lo, g))


class BandDoseGain:
    """The per-axis, per-band reference gains of dose matching (see the module docstring).

    :param road: the road's ``(ax, ay)`` on the plan grid (unfiltered) [m/s^2].
    :param tracked: the reference the MPC tracks, ``(ax, ay)`` [m/s^2].
    :param ts_s: plan step [s].
    :param gain_max: bound of the gains.
    :param warmup_s: planned time before the gains adapt [s].
    :param enabled: ``False``: the gains stay 1.
    :param horizon_s: how far ahead the plan's dose is to meet the road's [s].
    :param memory_s: window of the delivered share ``T^2`` [s].
    :param ay_max: the gains boost ``a_y`` nowhere above this (:func:`limit_boost`) [m/s^2].
    """

    def __init__(self, road: tuple[np.ndarray, np.ndarray],
                 tracked: tuple[np.ndarray, np.ndarray], ts_s: float, gain_max: float = 1.5,
                 warmup_s: float = 20.0, enabled: bool = True, horizon_s: float = 60.0,
                 memory_s: float = 60.0, ay_max: float = math.inf) -> None:
        self.enabled = enabled
        self.ay_max = ay_max
        self._tracked = tracked
        self._lo, self._hi = 1.0 / gain_max, gain_max
        self._warmup = int(round(warmup_s / ts_s))
        self._horizon = max(1, int(round(horizon_s / ts_s)))
        self._memory = max(8, int(round(memory_s / ts_s)))
        self._fs = 1.0 / ts_s
        self._sos = design_sos('wf', self._fs)
        self._every = max(1, int(round(1.0 / ts_s)))  # adapt once a second
        edges = FidelitySettings().band_edges_hz()[1:-1]
        self._edges = edges
        self._split = [band_split(x, self._fs, edges) for x in tracked]
        nb = len(edges) + 1
        self.band_gains = np.ones((2, nb))
        self.gain = [1.0, 1.0]
        self._road_w = [self._weight(x) for x in road]
        self._ref_cum = [np.concatenate([np.zeros((nb, 1)), np.cumsum(
            np.stack([self._weight(c) for c in sp]) ** 2, axis=1) / self._fs], axis=1)
            for sp in self._split]
        n = len(tracked[0])
        self._plan_w = np.zeros((2, n))
        self._cmd = np.zeros((2, n))
        self._zi: list[np.ndarray | None] = [None, None]
        self._done = 0

    def _weight(self, x: np.ndarray) -> np.ndarray:
        from scipy import signal

        return signal.sosfilt(self._sos, x, zi=signal.sosfilt_zi(self._sos) * x[0])[0]

    def command(self, k: int, n: int) -> np.ndarray:
        """Return the gained reference ``2 x (n + 1)`` from step ``k`` (zero past the end)."""
        out = np.zeros((2, n + 1))
        m = max(0, min(n + 1, self._split[0].shape[1] - k))
        for i in range(2):
            out[i, :m] = self.band_gains[i] @ self._split[i][:, k:k + m]
        if self.ay_max < math.inf:  # a pilot's plan (no cap otherwise: nothing to do)
            out[1, :m] = limit_boost(self._tracked[1][k:k + m], out[1, :m], self.ay_max)
        if m and k < self._cmd.shape[1]:
            self._cmd[:, k] = out[:, 0]
        return out

    def update(self, k: int, plan_x: np.ndarray, plan_y: np.ndarray) -> None:
        """Take the plan's points ``[.., k)`` (final by now) into account and adapt.

        Does nothing until a second of new points is there.
        """
        from scipy import signal

        if not self.enabled or k < self._done + self._every:
            return
        for i, x in enumerate((plan_x, plan_y)):
            seg = x[self._done:k]
            if self._zi[i] is None:
                self._zi[i] = signal.sosfilt_zi(self._sos) * seg[0]
            self._plan_w[i, self._done:k], self._zi[i] = signal.sosfilt(
                self._sos, seg, zi=self._zi[i])
        self._done = k
        if k < self._warmup:
            return
        for i in range(2):
            self._adapt(i, k)

    def _adapt(self, i: int, k: int) -> None:
        """Set axis ``i``'s band gains so its dose meets the road's ``horizon`` ahead."""
        n = self._plan_w.shape[1]
        end = min(k + self._horizon, n)
        ahead = self._ref_cum[i][:, end] - self._ref_cum[i][:, min(k, n)]
        need = (band_energy(self._road_w[i][:end], self._fs, self._edges)
                - band_energy(self._plan_w[i, :k], self._fs, self._edges))
        j = max(0, k - self._memory)
        hann = np.hanning(k - j)
        cmd_w = signal_weight(self._sos, self._cmd[i, j:k], self._cmd[i, j])
        plan_e = band_energy(self._plan_w[i, j:k] * hann, self._fs, self._edges)
        cmd_e = band_energy(cmd_w * hann, self._fs, self._edges)
        wide = self._gain(need.sum(), plan_e.sum(), cmd_e.sum(), ahead.sum(),
                          self.gain[i])
        g = self.band_gains[i]
        for b in range(len(g)):
            if ahead[b] >= MIN_BAND_SHARE * ahead.sum():
                g[b] = self._gain(need[b], plan_e[b], cmd_e[b], ahead[b], g[b])
            else:
                g[b] = wide
        total = float(ahead.sum())
        broad = math.sqrt(float(np.dot(g * g, ahead)) / total) if total > 1e-12 else wide
        # a mean of bounded gains, so bounded too (the clip only removes rounding)
        self.gain[i] = min(self._hi, max(self._lo, broad))

    def _gain(self, need: float, plan_e: float, cmd_e: float, ahead: float,
              old: float) -> float:
        """``sqrt(need / (T^2 ahead))`` within the bounds (``old`` when it says nothing)."""
        if plan_e <= 1e-12 or cmd_e <= 1e-12 or ahead <= 1e-12:
            return old
        g = math.sqrt(need * cmd_e / (plan_e * ahead)) if need > 0 else 0.0
        step = 1.0 + GAIN_RATE_PER_S * self._every / self._fs
        g = min(old * step, max(old / step, g))
        return min(self._hi, max(self._lo, g))


def signal_weight(sos: np.ndarray, x: np.ndarray, x0: float) -> np.ndarray:
    """Return ``x`` Wf-weighted (``sos``), the filter starting steady at ``x0``."""
    from scipy import signal

    return signal.sosfilt(sos, x, zi=signal.sosfilt_zi(sos) * x0)[0]


def limit_boost(ref: np.ndarray, cmd: np.ndarray, limit: float) -> np.ndarray:
    """Return ``cmd`` (the gained ``ref``) boosted nowhere above ``limit``, nor below |ref|."""
    over = (np.abs(cmd) > limit) & (np.abs(cmd) > np.abs(ref))
    return np.where(over, np.sign(cmd) * np.maximum(np.abs(ref), limit), cmd)
