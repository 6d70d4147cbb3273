"""MSDV benchmark: offline and streaming speed, offline/streaming agreement, Wf accuracy.

Run: ``.venv/bin/python benchmarks/bench_msdv.py``.  Targets (docs/DESIGN.md): 25 min of 50 Hz
six-axis data offline in under 50 ms; streaming under 20 us per sample.  Prints measured
numbers; timings are the median of several repeats (the machine may be shared).
"""

import argparse
import statistics
import time

import numpy as np
from scipy import signal

from motion_sickness import weighting as W
from motion_sickness.msdv import AXES, StreamingMsdv, compute_msdv


def data(fs=50.0, minutes=25.0, seed=0):
    """Return six axes of random-walk plus sine test data."""
    rng = np.random.default_rng(seed)
    n = int(fs * 60 * minutes)
    t = np.arange(n) / fs
    sig = {}
    for i, a in enumerate(AXES):
        x = np.cumsum(rng.normal(size=n)) * 0.01 + np.sin(2 * np.pi * (0.1 + 0.03 * i) * t)
        sig[a] = x * (0.1 if a in ('roll', 'pitch', 'yaw') else 1.0)
    return t, sig


def bilinear_wf(fs, prewarp=None):
    """Wf by the bilinear transform, section by section.

    ``prewarp``: None (plain), ``'section'`` (each section pre-warped at its own natural
    frequency) or a frequency [Hz] for every section.
    """
    rows = []
    for b, a in W.analog_sections('wf'):
        if prewarp is None:
            f0 = None
        elif prewarp == 'section':
            f0 = np.sqrt(a[2]) / (2 * np.pi)
        else:
            f0 = prewarp
        if f0:
            w = 2 * np.pi * f0
            k = w / np.tan(w / (2 * fs))
            bz, az = signal.bilinear(b, a, fs=k / 2)
        else:
            bz, az = signal.bilinear(b, a, fs=fs)
        bz = np.pad(bz, (3 - len(bz), 0)) if len(bz) < 3 else bz
        rows.append(np.concatenate([bz / az[0], az / az[0]]))
    return np.array(rows)


def main():
    """Run the benchmark and print the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=7)
    ap.add_argument('--stream-minutes', type=float, default=5.0,
                    help='minutes of data for the streaming timing (default 5)')
    args = ap.parse_args()

    t, sig = data()
    off = bench_offline(t, sig, args.repeats)
    bench_streaming(t, sig, int(50 * 60 * args.stream_minutes))
    check_agreement(t, sig, off)
    wf_accuracy()


def bench_offline(t, sig, repeats):
    """Time compute_msdv on the data (warm and cold filter cache); return its result."""
    compute_msdv(t, sig)  # warm the filter design cache, as a running system would
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        off = compute_msdv(t, sig)
        times.append(time.perf_counter() - t0)
    print(f'offline: 25 min, 50 Hz, 6 axes ({len(t)} samples x 6): median '
          f'{statistics.median(times) * 1e3:.1f} ms, best {min(times) * 1e3:.1f} ms '
          f'(target < 50 ms)')
    t0 = time.perf_counter()
    W._design_cached.cache_clear()
    compute_msdv(t, sig)
    print(f'offline incl. filter design (cold cache): {(time.perf_counter() - t0) * 1e3:.1f} ms')
    return off


def bench_streaming(t, sig, n_stream):
    """Time StreamingMsdv.push per sample over the first ``n_stream`` samples."""
    for axes in (AXES, ('x', 'y')):
        rows = list(zip(*(sig[a][:n_stream].tolist() for a in axes), strict=True))
        ts = t[:n_stream].tolist()
        per = []
        for _ in range(3):
            s = StreamingMsdv(50.0, axes)
            push = s.push
            t0 = time.perf_counter()
            for ti, xi in zip(ts, rows, strict=True):
                push(ti, xi)
            per.append((time.perf_counter() - t0) / n_stream * 1e6)
        print(f'streaming, {len(axes)} axes: median {statistics.median(per):.2f} us/sample, '
              f'best {min(per):.2f} us/sample (target < 20 us)')


def check_agreement(t, sig, off):
    """Print the largest relative difference of the streaming MSDV from the offline ``off``."""
    s = StreamingMsdv(50.0, AXES)
    rows = list(zip(*(sig[a].tolist() for a in AXES), strict=True))
    for ti, xi in zip(t.tolist(), rows, strict=True):
        s.push(ti, xi)
    on = s.result()
    rel = max(abs(on.axes[a].msdv / off.axes[a].msdv - 1) for a in AXES)
    rel = max(rel, abs(on.msdv_total / off.msdv_total - 1))
    print(f'offline vs streaming, 25 min six axes: max relative difference {rel:.2e} '
          f'(promise 1e-9)')


def wf_accuracy():
    """Print Wf's worst magnitude error in the bands, for this design and bilinear ones."""
    f = W.third_octave_bands(0.02, 2.0)
    print('Wf |digital|/|analog| - 1, worst over the 21 one-third-octave bands 0.02-2 Hz:')
    print(f'  {"fs [Hz]":>8} {"this design":>12} {"rotational":>11} {"bilinear":>10} '
          f'{"prewarp/section":>16} {"prewarp 2 Hz":>13}')
    for fs in (10.0, 20.0, 50.0, 100.0, 1000.0):
        ha = np.abs(W.analog_response('wf', f))
        har = np.abs(W.analog_response('wf', f, True))
        errs = [np.max(np.abs(np.abs(W.digital_response(W.design_sos('wf', fs), f, fs)) / ha - 1)),
                np.max(np.abs(np.abs(W.digital_response(W.design_sos('wf', fs, True), f, fs))
                              / har - 1))]
        for pw in (None, 'section', 2.0):
            sos = bilinear_wf(fs, pw)
            _, h = signal.sosfreqz(sos, worN=f, fs=fs)
            errs.append(np.max(np.abs(np.abs(h) / ha - 1)))
        print(f'  {fs:8g} {errs[0]:12.2e} {errs[1]:11.2e} {errs[2]:10.2e} {errs[3]:16.2e} '
              f'{errs[4]:13.2e}')


if __name__ == '__main__':
    main()
