"""Smoke tests of the low-level binding coahrs._core (the C core seen from Python).

Every function is called, argument errors must be ValueErrors naming the argument, update_batch
must equal repeated update bit for bit and release the GIL, and get_state/set_state must resume
bit for bit. References for the quaternion helpers are written here in plain NumPy.
"""

from __future__ import annotations

import math
import re
import threading
import time

import numpy as np
from coahrs.reference import EXTENDED_STATE_FIELDS
import pytest

_core = pytest.importorskip("coahrs._core")

FLAG_NAMES = [
    "FLAG_INITIALISED",
    "FLAG_NO_ACC",
    "FLAG_NO_MAG",
    "FLAG_BAD_GYR",
    "FLAG_BAD_DT",
    "FLAG_SATURATED",
    "FLAG_UNINITIALISED",
]
PARAM_KEYS = {
    "frame",
    "variant",
    # extended variant
    "acc_filter_tau", "acc_rejection", "acc_rejection_norm", "acc_rejection_gyr", "bias_at_rest",
    "rest_gyr_th", "rest_acc_th", "rest_min_time", "rest_filter_tau", "bias_rest_tau", "bias_in_motion",
    "bias_gain", "bias_gain_head", "bias_acc_tol", "bias_gyr_max", "bias_max", "warmup_k_lin_head", "warmup_bias_gain_head", "mag_rejection", "mag_norm_tol", "mag_dip_tol", "mag_ref_tau",
    "mag_disturbed_gain", "mag_recover_time", "mag_new_field_time",
    "mag_hard_iron_tracking", "mag_hard_iron_tau", "mag_hard_iron_min_spread", "mag_hard_iron_max_error",
    "mag_hard_iron_max_residual", "gyr_range", "max_dt", "init_time", "bias_sigma_motion", "bias_forgetting_time", "bias_sigma_init",
    "acc_filter_tau_clean", "acc_clean_tol",
    "k_sat",
    "k_lin",
    "boundary_layer",
    "lma_lambda",
    "lma_alpha",
    "lma_iterations",
    "mag_weight",
    "mag_inclination",
    "mag_inclination_from_data",
    "mount_gyr",
    "mount_acc",
    "mount_mag",
}
STATE_KEYS = {"quat", "mag_ref", "initialised", "mag_ref_set", "last_error", "last_flags"} | set(EXTENDED_STATE_FIELDS)


# ------------------------------------------------------------------------------------------------
# NumPy references and simulated data
# ------------------------------------------------------------------------------------------------


def np_quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def np_quat_to_matrix(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q


def quat_angle(a, b):
    """Rotation angle between two attitudes (sign-invariant), rad."""
    d = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return 2.0 * math.acos(min(1.0, d))


def refs(frame, theta=math.radians(60.0)):
    if frame == _core.FRAME_NED:
        return np.array([0.0, 0.0, -1.0]), np.array([math.cos(theta), 0.0, math.sin(theta)])
    return np.array([0.0, 0.0, 1.0]), np.array([0.0, math.cos(theta), -math.sin(theta)])


def simulate(n, seed=0, frame=0, dt=0.01, defects=True):
    """Random smooth motion with noise; a few bad samples when `defects`. Returns C-contiguous arrays."""
    rng = np.random.default_rng(seed)
    acc_ref, mag_ref = refs(frame)
    q = random_quats(rng, 1)[0]
    gyr = np.empty((n, 3))
    acc = np.empty((n, 3))
    mag = np.empty((n, 3))
    dts = dt * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, size=n))
    w = np.zeros(3)
    for k in range(n):
        if k % 50 == 0:
            w = rng.uniform(-3.0, 3.0, size=3)
        r = np_quat_to_matrix(q)
        gyr[k] = w
        acc[k] = 9.81 * r.T @ acc_ref
        mag[k] = 0.5 * r.T @ mag_ref
        rv = w * dts[k]
        a = np.linalg.norm(rv)
        dq = np.concatenate([[math.cos(a / 2)], rv * (math.sin(a / 2) / a if a > 0 else 0.5)])
        q = np_quat_mul(q, dq)
        q /= np.linalg.norm(q)
    gyr += 0.01 * rng.normal(size=gyr.shape)
    acc += 0.05 * rng.normal(size=acc.shape)
    mag += 0.005 * rng.normal(size=mag.shape)
    if defects:
        acc[11::97, 1] = np.nan
        acc[23::97] = 0.0
        mag[37::97, 2] = np.nan
        gyr[53::97, 0] = np.inf
        dts[61::97] = 0.0
        dts[67::97] = np.nan
    return gyr, acc, mag, dts


def run_single(obs, gyr, acc, mag, dts, dt_fixed=None):
    n = len(gyr)
    quats = np.empty((n, 4))
    flags = np.empty(n, dtype=np.uint32)
    for k in range(n):
        flags[k] = obs.update(gyr[k], acc[k], None if mag is None else mag[k], dt_fixed if dts is None else dts[k])
        quats[k] = obs.quat
    return quats, flags


# ------------------------------------------------------------------------------------------------
# Module contents and parameters
# ------------------------------------------------------------------------------------------------


def test_constants():
    values = [getattr(_core, name) for name in FLAG_NAMES]
    assert all(isinstance(v, int) and v > 0 and v & (v - 1) == 0 for v in values)
    assert len(set(values)) == len(values)
    assert _core.FLAG_INITIALISED == 1
    assert (_core.FRAME_NED, _core.FRAME_ENU) == (0, 1)


def test_default_params_round_trip():
    p = _core.default_params()
    assert set(p) == PARAM_KEYS == set(_core.PARAM_NAMES)
    assert p["frame"] == _core.FRAME_NED
    assert isinstance(p["lma_iterations"], int)
    assert isinstance(p["mag_inclination_from_data"], bool)
    for key in ("k_sat", "k_lin"):
        assert np.asarray(p[key]).shape == (3,)
    for key in ("mount_gyr", "mount_acc", "mount_mag"):
        np.testing.assert_array_equal(np.asarray(p[key]).reshape(3, 3), np.eye(3))
    # check_params({}) completes to the defaults; the dict feeds back unchanged
    for filled in (_core.check_params({}), _core.check_params(None), _core.check_params(p)):
        assert set(filled) == PARAM_KEYS
        for key in PARAM_KEYS:
            np.testing.assert_array_equal(np.asarray(filled[key]), np.asarray(p[key]))


def test_check_params_accepts_lists_arrays_scalars_and_matrices():
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = _core.check_params(
        {
            "frame": "enu",
            "k_sat": 0.1,
            "k_lin": [0.5, 0.6, 0.7],
            "boundary_layer": np.float64(0.02),
            "lma_iterations": np.int64(2),
            "mag_inclination_from_data": np.bool_(False),
            "mount_acc": r,
            "mount_mag": r.ravel().tolist(),
        }
    )
    assert out["frame"] == _core.FRAME_ENU
    np.testing.assert_array_equal(out["k_sat"], [0.1, 0.1, 0.1])
    np.testing.assert_array_equal(out["k_lin"], [0.5, 0.6, 0.7])
    assert out["lma_iterations"] == 2 and out["mag_inclination_from_data"] is False
    np.testing.assert_array_equal(out["mount_acc"], r.ravel())
    np.testing.assert_array_equal(out["mount_mag"], r.ravel())


@pytest.mark.parametrize(
    "key, value, cname",
    [
        ("frame", 2, "frame"),
        ("k_sat", [0.1, -1.0, 0.1], "k_sat"),
        ("k_sat", -1.0, "k_sat"),
        ("k_lin", [0.1, 0.1, float("nan")], "k_lin"),
        ("boundary_layer", 0.0, "boundary_layer"),
        ("lma_lambda", -0.01, "lma_lambda"),
        ("lma_alpha", 1.5, "lma_alpha"),
        ("lma_alpha", 0.0, "lma_alpha"),
        ("lma_iterations", 0, "lma_iterations"),
        ("mag_weight", -1.0, "mag_weight"),
        ("mag_inclination", 2.0, "mag_inclination"),
        ("mag_inclination", float("nan"), "mag_inclination"),
        ("mag_inclination_from_data", 2, "mag_inclination_from_data"),
        ("mount_gyr", 2.0 * np.eye(3), "mount_gyr"),
        ("mount_acc", np.diag([1.0, 1.0, -1.0]), "mount_acc"),
        ("mount_mag", np.zeros(9), "mount_mag"),
    ],
)
def test_check_params_out_of_range(key, value, cname):
    with pytest.raises(ValueError) as info:
        _core.check_params({key: value})
    msg = str(info.value)
    assert re.match(r"^(\S+) must be in \[(\S+), (\S+)\], got (\S+)", msg), msg
    assert msg.split(" ")[0].startswith(cname), msg
    # the same check guards the constructor and set_params (which keeps the old parameters)
    with pytest.raises(ValueError, match=re.escape(cname)):
        _core.Observer({key: value})
    obs = _core.Observer()
    before = obs.params
    with pytest.raises(ValueError, match=re.escape(cname)):
        obs.set_params({key: value})
    after = obs.params
    for k in PARAM_KEYS:
        np.testing.assert_array_equal(np.asarray(after[k]), np.asarray(before[k]))


def test_check_params_message_format():
    with pytest.raises(ValueError, match=r"^lma_alpha must be in \[[^,]+, 1\], got 1\.5$"):
        _core.check_params({"lma_alpha": 1.5})
    with pytest.raises(ValueError, match=r"^lma_iterations must be in \[1, \d+\], got 0$"):
        _core.check_params({"lma_iterations": 0})


@pytest.mark.parametrize(
    "params, word",
    [
        ({"not_a_param": 1.0}, "not_a_param"),
        ({"k_sat": [1.0, 2.0]}, "k_sat"),
        ({"k_lin": "fast"}, "k_lin"),
        ({"mount_gyr": np.eye(2)}, "mount_gyr"),
        ({"lma_iterations": 1.5}, "lma_iterations"),
        ({"boundary_layer": "x"}, "boundary_layer"),
        ({"frame": "XYZ"}, "frame"),
    ],
)
def test_check_params_bad_keys_and_shapes(params, word):
    with pytest.raises(ValueError, match=re.escape(word)):
        _core.check_params(params)
    with pytest.raises(ValueError, match=re.escape(word)):
        _core.Observer(params)


# ------------------------------------------------------------------------------------------------
# Observer
# ------------------------------------------------------------------------------------------------


def test_observer_basic_calls():
    gyr, acc, mag, dts = simulate(20, seed=1, defects=False)
    obs = _core.Observer()
    assert obs.get_state()["initialised"] is False
    f0 = obs.update(gyr[0], acc[0], mag[0], 0.01)
    assert isinstance(f0, int) and f0 & _core.FLAG_INITIALISED
    q = obs.quat
    assert isinstance(q, np.ndarray) and q.shape == (4,) and q.dtype == np.float64
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    # lists, tuples, float32 and non-contiguous arrays take the conversion path
    f = obs.update(list(gyr[1]), tuple(acc[1]), None, 0.01)
    assert f & _core.FLAG_NO_MAG
    obs.update(gyr[2].astype(np.float32), acc[2], mag[2].astype(np.float32), 0.01)
    obs.update(np.asfortranarray(gyr[3:6].T)[:, 0], acc[3], mag[3], 0.01)
    obs.update(gyr[4], acc[4], mag[4], 1)  # int dt
    d = obs.diagnostics()
    assert set(d) == {"error_angle", "error", "flags"}
    assert np.asarray(d["error"]).shape == (3,) and math.isfinite(d["error_angle"]) and isinstance(d["flags"], int)
    assert d["flags"] == obs.get_state()["last_flags"]
    # reset
    obs.reset(None)
    assert obs.get_state()["initialised"] is False
    obs.reset([2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(obs.quat, [1.0, 0.0, 0.0, 0.0])
    assert obs.get_state()["initialised"] is True
    obs.reset(np.array([1.0, 1.0, 0.0, 0.0]))
    np.testing.assert_allclose(obs.quat, [2**-0.5, 2**-0.5, 0.0, 0.0], rtol=0, atol=1e-15)
    obs.reset()


@pytest.mark.parametrize(
    "args, word",
    [
        ((np.zeros(2), np.ones(3), None, 0.01), "gyr"),
        ((np.zeros((1, 3)), np.ones(3), None, 0.01), "gyr"),
        ((np.zeros(3), np.ones(4), None, 0.01), "acc"),
        ((np.zeros(3), np.ones(3), np.ones(2), 0.01), "mag"),
        (([0.0, 0.0], [0.0, 0.0, 1.0], None, 0.01), "gyr"),
        (([0.0, 0.0, 0.0], [0.0, 1.0], None, 0.01), "acc"),
        (([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0], 0.01), "mag"),
        (([0.0, 0.0, 0.0], ["a", "b", "c"], None, 0.01), "acc"),
    ],
)
def test_update_argument_errors(args, word):
    obs = _core.Observer()
    with pytest.raises(ValueError, match=re.escape(word)):
        obs.update(*args)


def test_reset_argument_errors():
    obs = _core.Observer()
    with pytest.raises(ValueError, match="quat0"):
        obs.reset([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="quat0"):
        obs.reset([1.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="quat0"):
        obs.reset([1.0, 0.0, 0.0])


@pytest.mark.parametrize("frame", [0, 1])
@pytest.mark.parametrize("variant", ["dt", "dt_fixed", "6d"])
def test_update_batch_equals_update(frame, variant):
    gyr, acc, mag, dts = simulate(1500, seed=10 + frame, frame=frame)
    params = {"frame": frame}
    m = None if variant == "6d" else mag
    d = None if variant == "dt_fixed" else dts
    single_q, single_f = run_single(_core.Observer(params), gyr, acc, m, d, dt_fixed=0.01)
    obs = _core.Observer(params)
    q, f, _ = obs.update_batch(gyr, acc, m, d, 0.01)
    assert q.shape == (1500, 4) and q.dtype == np.float64 and q.flags.c_contiguous
    assert f.shape == (1500,) and f.dtype == np.uint32
    assert q.tobytes() == single_q.tobytes()
    np.testing.assert_array_equal(f, single_f)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=1e-14)
    assert f[0] & _core.FLAG_INITIALISED
    if variant == "dt":
        assert f[61] & _core.FLAG_BAD_DT and f[67] & _core.FLAG_BAD_DT
    assert f[11] & _core.FLAG_NO_ACC and f[23] & _core.FLAG_NO_ACC
    assert f[53] & _core.FLAG_BAD_GYR
    assert (f[37] & _core.FLAG_NO_MAG) and (variant != "6d" or (f & _core.FLAG_NO_MAG).all())
    # keyword form and chunking give the same result
    obs2 = _core.Observer(params)
    q1, f1, _ = obs2.update_batch(gyr=gyr[:700], acc=acc[:700], mag=None if m is None else m[:700],
                               dt=None if d is None else d[:700], dt_fixed=0.01)
    q2, f2, _ = obs2.update_batch(gyr[700:], acc[700:], None if m is None else m[700:],
                               None if d is None else d[700:], dt_fixed=0.01)
    assert np.concatenate([q1, q2]).tobytes() == q.tobytes()
    np.testing.assert_array_equal(np.concatenate([f1, f2]), f)


def test_update_batch_converts_layout_and_dtype():
    gyr, acc, mag, dts = simulate(300, seed=3)
    acc32 = acc.astype(np.float32)
    ref_q, ref_f, _ = _core.Observer().update_batch(gyr, acc32.astype(np.float64), mag, dts)
    # Fortran order, float32 and transposed views are converted to C-contiguous float64
    q, f, _ = _core.Observer().update_batch(np.asfortranarray(gyr), acc32, np.ascontiguousarray(mag.T).T, dts)
    assert q.tobytes() == ref_q.tobytes()
    np.testing.assert_array_equal(f, ref_f)
    q0, f0, _ = _core.Observer().update_batch(np.empty((0, 3)), np.empty((0, 3)), None, None, 0.01)
    assert q0.shape == (0, 4) and f0.shape == (0,)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(gyr=np.zeros((10, 2))), "gyr"),
        (dict(gyr=np.zeros(30)), "gyr"),
        (dict(acc=np.ones((9, 3))), "acc"),
        (dict(acc=np.ones((10, 3, 1))), "acc"),
        (dict(mag=np.ones((10, 4))), "mag"),
        (dict(mag=np.ones((11, 3))), "mag"),
        (dict(dt=np.full(9, 0.01)), "dt"),
        (dict(dt=np.full((10, 1), 0.01)), "dt"),
        (dict(dt=None, dt_fixed=None), "dt_fixed"),
        (dict(dt=None, dt_fixed=0.0), "dt_fixed"),
        (dict(dt=None, dt_fixed=float("nan")), "dt_fixed"),
    ],
)
def test_update_batch_argument_errors(kwargs, word):
    args = dict(gyr=np.zeros((10, 3)), acc=np.ones((10, 3)), mag=np.ones((10, 3)), dt=np.full(10, 0.01),
                dt_fixed=None)
    args.update(kwargs)
    obs = _core.Observer()
    state = obs.get_state()
    with pytest.raises(ValueError, match=r"\b" + re.escape(word) + r"\b"):
        obs.update_batch(**args)
    assert obs.get_state()["quat"].tobytes() == state["quat"].tobytes()


def _batch_input(n, seed):
    rng = np.random.default_rng(seed)
    gyr = rng.normal(scale=1.0, size=(n, 3))
    acc = np.tile([0.0, 0.0, -9.81], (n, 1)) + rng.normal(scale=0.5, size=(n, 3))
    mag = np.tile([0.25, 0.0, 0.43], (n, 1)) + rng.normal(scale=0.02, size=(n, 3))
    return gyr, acc, mag


def test_update_batch_threads_match_single_thread():
    params = {"lma_iterations": 4}
    inputs = [_batch_input(200_000, seed) for seed in (1, 2)]
    expected = [_core.Observer(params).update_batch(g, a, m, None, 0.005) for g, a, m in inputs]
    results = [None, None]
    barrier = threading.Barrier(2)

    def work(i):
        obs = _core.Observer(params)
        barrier.wait()
        results[i] = obs.update_batch(*inputs[i], None, 0.005)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for (q, f, _), (eq, ef, _) in zip(results, expected):
        assert q.tobytes() == eq.tobytes()
        np.testing.assert_array_equal(f, ef)


def test_update_batch_releases_the_gil():
    """While update_batch runs in a thread, the main thread keeps executing Python code.

    With the GIL held for the whole C loop the main thread would stall for the duration of the
    call; released, the longest pause is about one interpreter switch interval.
    """
    params = {"lma_iterations": 8}
    n = 50_000
    while True:
        g, a, m = _batch_input(n, 5)
        t0 = time.perf_counter()
        _core.Observer(params).update_batch(g, a, m, None, 0.005)
        duration = time.perf_counter() - t0
        if duration > 0.3 or n >= 3_200_000:
            break
        n *= 2
    assert duration > 0.1, f"update_batch too fast to measure ({duration:.3f} s for {n} samples)"

    done = threading.Event()
    obs = _core.Observer(params)

    def work():
        obs.update_batch(g, a, m, None, 0.005)
        done.set()

    worker = threading.Thread(target=work)
    # The clock starts before the worker does: a stall anywhere in its run shows up as a gap.
    last = time.perf_counter()
    max_gap = 0.0
    ticks = 0
    worker.start()
    while not done.is_set():
        now = time.perf_counter()
        max_gap = max(max_gap, now - last)
        last = now
        ticks += 1
    max_gap = max(max_gap, time.perf_counter() - last)
    worker.join()
    assert max_gap < 0.5 * duration, (
        f"the main thread stalled for {max_gap:.3f} s during a {duration:.3f} s update_batch: GIL not released"
    )
    assert ticks > 100


def test_observer_busy_while_batch_runs():
    """Using an Observer while its update_batch runs in another thread raises instead of racing."""
    g, a, m = _batch_input(400_000, 7)
    obs = _core.Observer({"lma_iterations": 8})
    errors = []
    finished = threading.Event()

    def work():
        obs.update_batch(g, a, m, None, 0.005)
        finished.set()

    worker = threading.Thread(target=work)
    worker.start()
    # Best effort: poke the observer until the batch is over; every poke either raises
    # RuntimeError (batch running) or succeeds (before it started / after it ended).
    while not finished.is_set():
        try:
            obs.get_state()
        except RuntimeError as e:
            errors.append(e)
            break
        time.sleep(0.001)
    worker.join()
    if not errors:
        pytest.skip("the batch finished before the main thread could observe it")
    assert "update_batch" in str(errors[0])


def test_state_round_trip_bit_for_bit():
    gyr, acc, mag, dts = simulate(2000, seed=20)
    split = 900
    a = _core.Observer({"frame": 1})
    a.update_batch(gyr[:split], acc[:split], mag[:split], dts[:split])
    state = a.get_state()
    assert set(state) == STATE_KEYS
    assert state["initialised"] is True and state["mag_ref_set"] is True
    assert isinstance(state["last_flags"], int)
    for key, n in (("quat", 4), ("mag_ref", 3), ("last_error", 3)):
        assert np.asarray(state[key]).shape == (n,)

    b = _core.Observer({"frame": 1, "k_lin": 3.0})  # other parameters and history first
    b.update_batch(gyr[:50], acc[:50], mag[:50], dts[:50])
    b.set_params({"k_lin": a.params["k_lin"]})
    b.set_state(state)
    got = b.get_state()
    for key in STATE_KEYS:
        assert np.asarray(got[key]).tobytes() == np.asarray(state[key]).tobytes(), key

    qa, fa, _ = a.update_batch(gyr[split:], acc[split:], mag[split:], dts[split:])
    qb, fb, _ = b.update_batch(gyr[split:], acc[split:], mag[split:], dts[split:])
    assert qa.tobytes() == qb.tobytes()
    np.testing.assert_array_equal(fa, fb)

    # rewinding replays exactly; a state made of plain lists/floats works too
    a.set_state({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in state.items()})
    qa2, fa2, _ = a.update_batch(gyr[split:], acc[split:], mag[split:], dts[split:])
    assert qa2.tobytes() == qa.tobytes()
    np.testing.assert_array_equal(fa2, fa)

    # streaming continuation equals the batch
    c = _core.Observer({"frame": 1})
    c.set_state(state)
    qc, fc = run_single(c, gyr[split:], acc[split:], mag[split:], dts[split:])
    assert qc.tobytes() == qa.tobytes()
    np.testing.assert_array_equal(fc, fa)


def test_set_state_partial_and_errors():
    obs = _core.Observer()
    obs.set_state({"quat": [0.0, 1.0, 0.0, 0.0], "initialised": True})
    np.testing.assert_array_equal(obs.quat, [0.0, 1.0, 0.0, 0.0])
    assert obs.get_state()["initialised"] is True
    with pytest.raises(ValueError, match="bogus"):
        obs.set_state({"bogus": 1})
    with pytest.raises(ValueError, match="quat"):
        obs.set_state({"quat": [1.0, 0.0]})
    with pytest.raises(ValueError, match="last_flags"):
        obs.set_state({"last_flags": -1})
    with pytest.raises(TypeError):
        obs.set_state([1, 2, 3])


def test_set_params_keeps_state_and_other_params():
    gyr, acc, mag, dts = simulate(200, seed=4, defects=False)
    obs = _core.Observer({"lma_alpha": 0.5})
    obs.update_batch(gyr, acc, mag, dts)
    before = obs.get_state()
    obs.set_params({"k_lin": 1.5})
    p = obs.params
    np.testing.assert_array_equal(p["k_lin"], [1.5, 1.5, 1.5])
    assert p["lma_alpha"] == 0.5
    after = obs.get_state()
    for key in STATE_KEYS:
        assert np.asarray(after[key]).tobytes() == np.asarray(before[key]).tobytes(), key


# ------------------------------------------------------------------------------------------------
# Free functions
# ------------------------------------------------------------------------------------------------


def test_quaternion_helpers_match_numpy():
    rng = np.random.default_rng(30)
    qs = random_quats(rng, 600)
    vs = rng.normal(size=(300, 3))
    for a, b, v in zip(qs[:300], qs[300:], vs):
        np.testing.assert_allclose(_core.quat_mul(a, b), np_quat_mul(a, b), rtol=0, atol=1e-15)
        np.testing.assert_allclose(_core.quat_rotate(a, v), np_quat_to_matrix(a) @ v, rtol=0,
                                   atol=1e-14 * np.linalg.norm(v))
        r = np_quat_to_matrix(a)
        for m in (r, r.ravel(), r.tolist()):
            q = _core.quat_from_matrix(m)
            assert q[0] >= 0.0
            np.testing.assert_allclose(q, a, rtol=0, atol=1e-14)
    # rotation vectors, small and large, against the closed form
    for angle in np.concatenate([10.0 ** rng.uniform(-14, -3, 100), rng.uniform(0, 4 * np.pi, 100)]):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        q = _core.quat_from_rotvec(angle * axis)
        expect = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
        np.testing.assert_allclose(q, expect, rtol=1e-13, atol=1e-15 * max(1.0, angle))
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
    np.testing.assert_array_equal(_core.quat_from_rotvec([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    # list inputs; shape errors name the argument
    np.testing.assert_array_equal(_core.quat_mul([1, 0, 0, 0], [0, 1, 0, 0]), [0, 1, 0, 0])
    for call, word in (
        (lambda: _core.quat_mul([1, 0, 0], [1, 0, 0, 0]), "a"),
        (lambda: _core.quat_mul([1, 0, 0, 0], [1, 0]), "b"),
        (lambda: _core.quat_rotate([1, 0, 0, 0], [1, 0]), "v"),
        (lambda: _core.quat_rotate([1, 0, 0], [1, 0, 0]), "q"),
        (lambda: _core.quat_from_rotvec([1, 0]), "rv"),
        (lambda: _core.quat_from_matrix(np.eye(2)), "m"),
    ):
        with pytest.raises(ValueError, match=rf"^{word}\b"):
            call()


@pytest.mark.parametrize("frame", [0, 1])
def test_lma_step_and_attitude_from_vectors(frame):
    rng = np.random.default_rng(40 + frame)
    acc_ref, mag_ref = refs(frame, math.radians(65.0))
    for q_true in random_quats(rng, 50):
        r = np_quat_to_matrix(q_true)
        acc = 9.81 * r.T @ acc_ref
        mag = 0.45 * r.T @ mag_ref
        q = _core.attitude_from_vectors(acc, mag, acc_ref, mag_ref)
        assert quat_angle(q, q_true) < 1e-7
        q6 = _core.attitude_from_vectors(acc, None, acc_ref)
        np.testing.assert_allclose(np_quat_to_matrix(q6) @ (acc / 9.81), acc_ref, atol=1e-12)
        # repeated LMA steps from far away converge
        q = random_quats(rng, 1)[0]
        for _ in range(200):
            q = _core.lma_step(q, acc, mag, acc_ref, mag_ref, 0.01, 1.0, 1.0)
            q /= np.linalg.norm(q)
        assert quat_angle(q, q_true) < math.radians(0.1)
        # gravity only: mag_ref may be None
        q1 = _core.lma_step(q, acc, None, acc_ref, None, 0.05, 0.5, 1.0)
        assert q1.shape == (4,) and abs(np.linalg.norm(q1) - 1.0) < 1e-12
    with pytest.raises(ValueError, match="attitude_from_vectors"):
        _core.attitude_from_vectors([0.0, 0.0, 0.0], None, acc_ref)
    with pytest.raises(ValueError, match="attitude_from_vectors"):
        _core.attitude_from_vectors(acc_ref, 2.0 * acc_ref, acc_ref, mag_ref)
    with pytest.raises(ValueError, match=r"^acc\b"):
        _core.attitude_from_vectors([0.0, 1.0], None, acc_ref)
    with pytest.raises(ValueError, match="mag_ref"):
        _core.attitude_from_vectors(acc_ref, mag_ref, acc_ref, None)
    with pytest.raises(ValueError, match=r"^q\b"):
        _core.lma_step([1.0, 0.0, 0.0], acc_ref, None, acc_ref, None, 0.01, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"^acc_ref\b"):
        _core.lma_step([1.0, 0.0, 0.0, 0.0], acc_ref, None, [0.0, 1.0], None, 0.01, 1.0, 1.0)


def test_crossover():
    assert _core.crossover_rad_s(1.0, 2.0, 0.5) == pytest.approx(4.0, rel=1e-15)
    p = _core.default_params()
    k = _core.crossover_rad_s(float(p["k_sat"][0]), float(p["k_lin"][0]), p["boundary_layer"])
    assert k == pytest.approx(p["k_sat"][0] / p["boundary_layer"] + p["k_lin"][0])
