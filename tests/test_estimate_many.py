"""coahrs.estimate_many: many recordings at once, in threads, with the GIL released in the C loop."""

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

import coahrs
from coahrs import _core, sim
from coahrs.io import example_recording

RATE = 100.0


@pytest.fixture(scope="module")
def recs():
    # Different lengths, so that a mix-up of the order would show.
    return [sim.make_recording(kind, dur, RATE, seed=seed) for kind, dur, seed in
            (("robot", 20.0, 1), ("human", 35.0, 2), ("random", 12.0, 3), ("static", 27.0, 4), ("human", 8.0, 5))]


def sequential(recs, **kw):
    return [coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, **kw) for r in recs]


@pytest.mark.parametrize("variant", ["paper", "extended", "offline"])
@pytest.mark.parametrize("threads", [1, 2, 3, None])
def test_results_equal_sequential_estimate_bit_for_bit_in_input_order(recs, variant, threads):
    want = sequential(recs, variant=variant, frame="ENU")
    got = coahrs.estimate_many([(r.gyr, r.acc, r.mag) for r in recs], threads=threads, rate_hz=RATE,
                               variant=variant, frame="ENU")
    assert len(got) == len(recs)
    for w, g in zip(want, got):
        assert g.shape == w.shape
        np.testing.assert_array_equal(g, w)


def test_every_recording_form(recs):
    r0, r1, r2, r3, r4 = recs
    t2 = np.arange(len(r2.gyr)) / RATE
    forms = [
        {"gyr": r0.gyr, "acc": r0.acc, "mag": r0.mag},                     # dict, shared rate
        {"gyr": r1.gyr, "acc": r1.acc, "rate_hz": 50.0},                    # dict, own rate, 6D
        (r2.gyr, r2.acc, r2.mag, t2),                                      # tuple with timestamps
        [r3.gyr, r3.acc, None, 200.0],                                      # list with own rate
        SimpleNamespace(gyr=r4.gyr, acc=r4.acc, mag=r4.mag, rate_hz=RATE),  # a Recording look-alike
    ]
    want = [
        coahrs.estimate(r0.gyr, r0.acc, r0.mag, rate_hz=RATE, variant="extended"),
        coahrs.estimate(r1.gyr, r1.acc, rate_hz=50.0, variant="extended"),
        coahrs.estimate(r2.gyr, r2.acc, r2.mag, timestamps_s=t2, variant="extended"),
        coahrs.estimate(r3.gyr, r3.acc, None, rate_hz=200.0, variant="extended"),
        coahrs.estimate(r4.gyr, r4.acc, r4.mag, rate_hz=RATE, variant="extended"),
    ]
    got = coahrs.estimate_many(forms, threads=2, rate_hz=RATE, variant="extended")
    for w, g in zip(want, got):
        np.testing.assert_array_equal(g, w)


def test_a_broad_recording_object():
    rec = example_recording()
    got = coahrs.estimate_many([rec, rec], frame="ENU", variant="extended")
    want = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU", variant="extended")
    np.testing.assert_array_equal(got[0], want)
    np.testing.assert_array_equal(got[1], want)


def test_estimate_options_pass_through(recs):
    got = coahrs.estimate_many(recs[:3], threads=2, rate_hz=RATE, variant="extended", full_output=True,
                               dtype=np.float32, k_lin_head=0.05)
    for r, g in zip(recs[:3], got):
        w = coahrs.estimate(r.gyr, r.acc, r.mag, rate_hz=RATE, variant="extended", full_output=True,
                            dtype=np.float32, k_lin_head=0.05)
        assert isinstance(g, coahrs.Estimate) and g.quat.dtype == np.float32
        np.testing.assert_array_equal(g.quat, w.quat)
        np.testing.assert_array_equal(g.flags, w.flags)
        np.testing.assert_array_equal(g.gyr_bias, w.gyr_bias)
    q, f = coahrs.estimate_many(recs[:1], rate_hz=RATE, return_flags=True)[0]
    assert f.dtype == np.uint32 and len(f) == len(q)
    assert coahrs.estimate_many([], rate_hz=RATE) == []


def test_errors_name_the_recording(recs):
    r = recs[0]
    good = (r.gyr, r.acc, r.mag)
    with pytest.raises(ValueError, match=r"^recordings\[1\]: acc has 9 samples but gyr has 10"):
        coahrs.estimate_many([good, (r.gyr[:10], r.acc[:9])], threads=2, rate_hz=RATE)
    with pytest.raises(ValueError, match=r"^recordings\[0\]: give exactly one of rate_hz and timestamps_s"):
        coahrs.estimate_many([good])
    with pytest.raises(ValueError, match=r"^recordings\[1\]: rate_hz must be a positive number"):
        coahrs.estimate_many([good, {"gyr": r.gyr, "acc": r.acc, "rate_hz": "fast"}], threads=1, rate_hz=RATE)
    with pytest.raises(ValueError, match=r"^recordings\[0\]: unknown parameter 'k_foo'"):
        coahrs.estimate_many([good, good], threads=2, rate_hz=RATE, k_foo=1)
    with pytest.raises(ValueError, match=r"recordings\[1\] has unknown key 'magnetometer'"):
        coahrs.estimate_many([good, {"gyr": r.gyr, "acc": r.acc, "magnetometer": r.mag}], rate_hz=RATE)
    with pytest.raises(ValueError, match=r"recordings\[0\] lacks the key 'acc'"):
        coahrs.estimate_many([{"gyr": r.gyr}], rate_hz=RATE)
    with pytest.raises(ValueError, match=r"recordings\[0\] gives both rate_hz and timestamps_s"):
        coahrs.estimate_many([{"gyr": r.gyr, "acc": r.acc, "rate_hz": RATE, "timestamps_s": r.t_s}])
    with pytest.raises(ValueError, match=r"recordings\[1\] must be \(gyr, acc\)"):
        coahrs.estimate_many([good, (r.gyr,)], rate_hz=RATE)
    with pytest.raises(ValueError, match=r"recordings\[0\] must be a dict"):
        coahrs.estimate_many([42], rate_hz=RATE)
    with pytest.raises(ValueError, match="recordings must be a list"):
        coahrs.estimate_many({"gyr": r.gyr, "acc": r.acc}, rate_hz=RATE)
    with pytest.raises(ValueError, match="recordings must be a list"):
        coahrs.estimate_many(np.zeros((2, 10, 3)), rate_hz=RATE)
    with pytest.raises(ValueError, match="mag belongs in each recording"):
        coahrs.estimate_many([good], rate_hz=RATE, mag=r.mag)
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads must be a positive integer"):
            coahrs.estimate_many([good], threads=bad, rate_hz=RATE)
    with pytest.raises(ValueError, match="errors must be"):
        coahrs.estimate_many([good], errors="ignore", rate_hz=RATE)


def test_the_error_is_the_first_failed_recording_and_chained(recs):
    r = recs[0]
    good = (r.gyr, r.acc, r.mag)
    bad1 = (r.gyr[:5], r.acc[:4], None)
    bad3 = (r.gyr[:5], np.full((5, 3), np.nan), "not a field")
    with pytest.raises(ValueError) as info:
        coahrs.estimate_many([good, bad1, good, bad3], threads=2, rate_hz=RATE)
    assert str(info.value).startswith("recordings[1]: ")
    assert isinstance(info.value.__cause__, ValueError) and info.value.index == 1


def test_errors_return_keeps_the_other_results(recs):
    r = recs[0]
    good = (r.gyr, r.acc, r.mag)
    out = coahrs.estimate_many([good, (r.gyr[:5], r.acc[:4]), good], threads=2, rate_hz=RATE, errors="return")
    want = coahrs.estimate(*good, rate_hz=RATE)
    np.testing.assert_array_equal(out[0], want)
    np.testing.assert_array_equal(out[2], want)
    assert isinstance(out[1], ValueError) and str(out[1]).startswith("recordings[1]: acc has 4 samples")
    assert out[1].index == 1


def longest_pause_while(fn):
    """Run fn in another thread; (its duration, the longest pause of this thread meanwhile), seconds.

    This thread takes its first time stamp before the other can start fn (it holds the GIL from
    releasing the other until then), so a call that holds the GIL throughout shows as one pause
    as long as the call.
    """
    go, done = threading.Event(), threading.Event()
    span = []

    def work():
        go.wait()
        t0 = time.perf_counter()
        fn()
        span.append(time.perf_counter() - t0)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    go.set()
    last = time.perf_counter()
    longest = 0.0
    while not done.is_set():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
    longest = max(longest, time.perf_counter() - last)  # the pause that ended with the other thread
    t.join()
    return span[0], longest


def test_update_batch_releases_the_gil():
    # While one thread is inside the C loop, this one keeps running. Were the GIL held, this thread
    # would stop for the whole loop (as it does for the control, a builtin that holds the GIL).
    n = 1_000_000
    rng = np.random.default_rng(0)
    g = rng.normal(0.0, 0.1, (n, 3))
    a = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(0.0, 0.05, (n, 3))
    m = np.tile([20.0, 0.0, 40.0], (n, 1))
    duration, pause = longest_pause_while(lambda: _core.Observer(None).update_batch(g, a, m, None, 0.01))
    assert pause < 0.5 * duration, (pause, duration)
    values = np.random.default_rng(1).random(1_000_000).tolist()
    duration, pause = longest_pause_while(lambda: sorted(values))
    assert pause > 0.5 * duration, (pause, duration)  # the control: a builtin that holds the GIL
