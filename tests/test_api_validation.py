"""The Python API rejects bad arguments with a ValueError naming the argument and the value (issue 6).

One table of calls with a wrong shape, a dtype that cannot be converted, mismatched lengths, a
non-finite or non-positive rate, an unknown parameter, an out-of-range parameter or an unknown
frame/variant name.  Each must raise ValueError (TypeError only where the package documents it)
whose message contains the argument's name and the offending value or shape: the ``tokens`` of
the case, all of them.

Calls that do not do so yet are marked ``xfail(strict=True)`` with what they do instead, so that
they turn into a failure (XPASS) once fixed and the mark can go.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import coahrs
from coahrs import calibration

N = 20
RNG = np.random.default_rng(7)
GYR = RNG.normal(0.0, 0.1, (N, 3))
ACC = np.array([0.0, 0.0, 9.81]) + RNG.normal(0.0, 0.05, (N, 3))
MAG = np.array([20.0, 0.0, 40.0]) + RNG.normal(0.0, 0.5, (N, 3))
T = np.arange(N) / 100.0
Q = np.tile([1.0, 0.0, 0.0, 0.0], (N, 1))
STR3 = np.full((N, 3), "a")
OBJ3 = np.full((N, 3), None, dtype=object)
CPLX3 = GYR + 1j


def est(**kw):
    args = dict(gyr=GYR, acc=ACC, mag=MAG, rate_hz=100.0, variant="paper")
    args.update(kw)
    return lambda: coahrs.estimate(args.pop("gyr"), args.pop("acc"), args.pop("mag"), **args)


def est_ext(**kw):
    return est(variant="extended", **kw)


def obs(**kw):
    return lambda: coahrs.Observer(**{"rate_hz": 100.0, "variant": "paper", **kw})


def upd(*args, **kw):
    def call():
        o = coahrs.Observer(100.0, variant="paper")
        a = {"gyr": GYR[0], "acc": ACC[0], "mag": MAG[0]}
        a.update(zip(("gyr", "acc", "mag"), args))
        a.update(kw)
        return o.update(**a)
    return call


def proc(**kw):
    def call():
        a = {"gyr": GYR, "acc": ACC, "mag": MAG}
        a.update(kw)
        return coahrs.Observer(100.0, variant="paper").process(**a)
    return call


def xfail(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


# (id, call, tokens the message must contain[, mark])
CASES = [
    # -- estimate: shapes ------------------------------------------------------------------
    ("estimate-gyr-1d", est(gyr=GYR[:, 0]), ["gyr", "(20,)"]),
    ("estimate-gyr-n2", est(gyr=GYR[:, :2]), ["gyr", "(20, 2)"]),
    ("estimate-gyr-n4", est(gyr=np.hstack([GYR, GYR[:, :1]])), ["gyr", "(20, 4)"]),
    ("estimate-gyr-3d", est(gyr=GYR[:, :, None]), ["gyr", "(20, 3, 1)"]),
    ("estimate-acc-n2", est(acc=ACC[:, :2]), ["acc", "(20, 2)"]),
    ("estimate-mag-n4", est(mag=np.hstack([MAG, MAG[:, :1]])), ["mag", "(20, 4)"]),
    ("estimate-gyr-scalar", est(gyr=1.0), ["gyr", "()"]),
    # -- estimate: dtypes ------------------------------------------------------------------
    ("estimate-gyr-strings", est(gyr=STR3), ["gyr", "<U1"]),
    ("estimate-acc-text", est(acc="abc"), ["acc", "'abc'"]),
    ("estimate-gyr-object-none", est(gyr=OBJ3), ["gyr", "object"]),
    ("estimate-gyr-complex", est(gyr=CPLX3), ["gyr", "complex"]),
    ("estimate-mag-ragged", est(mag=[[1.0, 2.0, 3.0]] * (N - 1) + [[1.0, 2.0]]), ["mag"]),
    # -- estimate: lengths -----------------------------------------------------------------
    ("estimate-acc-short", est(acc=ACC[:-1]), ["acc", "19", "20"]),
    ("estimate-mag-long", est(mag=np.vstack([MAG, MAG[:1]])), ["mag", "21", "20"]),
    ("estimate-timestamps-short", est(rate_hz=None, timestamps_s=T[:-1]), ["timestamps_s", "(19,)", "(20,)"]),
    ("estimate-timestamps-2d", est(rate_hz=None, timestamps_s=T[:, None]), ["timestamps_s", "(20, 1)"]),
    ("estimate-timestamps-nan", est(rate_hz=None, timestamps_s=np.r_[T[:5], np.nan, T[6:]]),
     ["timestamps_s[5]", "nan"]),
    ("estimate-timestamps-text", est(rate_hz=None, timestamps_s=["a"] * N), ["timestamps_s", "'a'"]),
    # -- estimate: rate and timing ---------------------------------------------------------
    ("estimate-rate-nan", est(rate_hz=float("nan")), ["rate_hz", "nan"]),
    ("estimate-rate-inf", est(rate_hz=float("inf")), ["rate_hz", "inf"]),
    ("estimate-rate-zero", est(rate_hz=0.0), ["rate_hz", "0.0"]),
    ("estimate-rate-negative", est(rate_hz=-100.0), ["rate_hz", "-100.0"]),
    ("estimate-rate-text", est(rate_hz="fast"), ["rate_hz", "'fast'"]),
    ("estimate-rate-array", est(rate_hz=np.array([100.0, 200.0])), ["rate_hz", "100", "200"]),
    ("estimate-no-timing", est(rate_hz=None), ["rate_hz", "timestamps_s"]),
    ("estimate-both-timings", est(timestamps_s=T), ["rate_hz", "timestamps_s"]),
    # -- estimate: names -------------------------------------------------------------------
    ("estimate-frame", est(frame="XYZ"), ["frame", "'XYZ'"]),
    ("estimate-frame-type", est(frame=None), ["frame", "None"]),
    ("estimate-variant", est(variant="fast"), ["variant", "'fast'"]),
    ("estimate-dtype", est(dtype="int32"), ["dtype", "'int32'"]),
    ("estimate-unknown-param", est(foo=1.0), ["'foo'"]),
    ("estimate-extended-param-in-paper", est(k_sat_incl=1.0), ["'k_sat_incl'"]),
    ("estimate-paper-param-in-extended", est_ext(k_sat=1.0), ["'k_sat'"]),
    # -- estimate: parameter values --------------------------------------------------------
    ("param-k_sat-negative", est(k_sat=-1.0), ["k_sat", "-1"]),
    ("param-k_sat-nan", est(k_sat=float("nan")), ["k_sat", "nan"]),
    ("param-k_sat-two-values", est(k_sat=[1.0, 2.0]), ["k_sat", "[1.0, 2.0]"]),
    ("param-k_sat-text", est(k_sat="abc"), ["k_sat", "'abc'"]),
    ("param-k_lin-negative", est(k_lin=[0.1, -0.2, 0.1]), ["k_lin", "-0.2"]),
    ("param-boundary_layer-zero", est(boundary_layer=0.0), ["boundary_layer", "0"]),
    ("param-boundary_layer-negative", est(boundary_layer=-0.1), ["boundary_layer", "-0.1"]),
    ("param-boundary_layer-nan", est(boundary_layer=float("nan")), ["boundary_layer", "nan"]),
    ("param-boundary_layer-text", est(boundary_layer="x"), ["boundary_layer", "'x'"]),
    ("param-lma_lambda-negative", est(lma_lambda=-1.0), ["lma_lambda", "-1"]),
    ("param-lma_alpha-zero", est(lma_alpha=0.0), ["lma_alpha", "0"]),
    ("param-lma_alpha-inf", est(lma_alpha=float("inf")), ["lma_alpha", "inf"]),
    ("param-lma_iterations-zero", est(lma_iterations=0), ["lma_iterations", "0"]),
    ("param-lma_iterations-float", est(lma_iterations=2.5), ["lma_iterations", "2.5"]),
    ("param-lma_iterations-huge", est(lma_iterations=10 ** 6), ["lma_iterations", "1e+06"]),
    ("param-mag_weight-negative", est(mag_weight=-1.0), ["mag_weight", "-1"]),
    ("param-mag_inclination_deg-out-of-range", est(mag_inclination_deg=120.0), ["mag_inclination_deg", "120"]),
    ("param-mag_inclination_deg-nan", est(mag_inclination_deg=float("nan")), ["mag_inclination_deg", "nan"]),
    ("param-mag_inclination_deg-text", est(mag_inclination_deg="x"), ["mag_inclination_deg", "'x'"]),
    ("param-mount_gyr-2x2", est(mount_gyr=np.eye(2)), ["mount_gyr", "(2, 2)"]),
    ("param-mount_acc-text", est(mount_acc="abc"), ["mount_acc", "'abc'"]),
    ("param-mount_mag-zero-quat", est(mount_mag=[0.0, 0.0, 0.0, 0.0]), ["mount_mag"]),
    ("param-mount_gyr-not-a-rotation", est(mount_gyr=2.0 * np.eye(3)), ["mount_gyr"]),
    ("param-k_sat_incl-negative", est_ext(k_sat_incl=-1.0), ["k_sat_incl", "-1"]),
    ("param-k_lin_head-nan", est_ext(k_lin_head=float("nan")), ["k_lin_head", "nan"]),
    ("param-acc_rejection-text", est_ext(acc_rejection="yes"), ["acc_rejection", "'yes'"]),
    ("param-bias_max_dps-nan", est_ext(bias_max_dps=float("nan")), ["bias_max_dps", "nan"]),
    ("param-rest_min_time_s-negative", est_ext(rest_min_time_s=-1.0), ["rest_min_time_s", "-1"]),
    ("param-acc_filter_tau_s-inf", est_ext(acc_filter_tau_s=float("inf")), ["acc_filter_tau_s", "inf"]),
    ("param-mag_norm_tol-text", est_ext(mag_norm_tol="x"), ["mag_norm_tol", "'x'"]),
    # -- estimate: other arguments ---------------------------------------------------------
    ("estimate-initial_quat-zero", est(initial_quat=[0.0, 0.0, 0.0, 0.0]), ["initial_quat", "0.0"]),
    ("estimate-initial_quat-3", est(initial_quat=[1.0, 0.0, 0.0]), ["initial_quat", "[1.0, 0.0, 0.0]"]),
    ("estimate-initial_quat-nan", est(initial_quat=[np.nan, 0.0, 0.0, 0.0]), ["initial_quat", "nan"]),
    ("estimate-mag_calibration-without-mag", est(mag=None, mag_calibration={"offset": [0, 0, 0]}),
     ["mag_calibration", "mag"]),
    ("estimate-mag_calibration-bad-dict", est(mag_calibration={"offset": [0, 0]}), ["mag_calibration", "'matrix'"]),
    # -- Observer --------------------------------------------------------------------------
    ("observer-rate-zero", obs(rate_hz=0.0), ["rate_hz", "0.0"]),
    ("observer-rate-nan", obs(rate_hz=float("nan")), ["rate_hz", "nan"]),
    ("observer-rate-negative", obs(rate_hz=-1), ["rate_hz", "-1"]),
    ("observer-rate-text", obs(rate_hz="x"), ["rate_hz", "'x'"]),
    ("observer-frame", obs(frame="enu"), ["frame", "'enu'"]),
    ("observer-variant", obs(variant="offline"), ["variant", "offline"]),
    ("observer-variant-unknown", obs(variant="kalman"), ["variant", "'kalman'"]),
    ("observer-unknown-param", obs(gain=1.0), ["'gain'"]),
    ("observer-boundary_layer-zero", obs(boundary_layer=0), ["boundary_layer", "0"]),
    ("observer-dtype", obs(dtype=np.int16), ["dtype", "int16"]),
    ("update-gyr-2", upd([0.0, 0.0]), ["gyr", "2"]),
    ("update-gyr-2d", upd(GYR[:2]), ["gyr", "(2, 3)"]),
    ("update-acc-4", upd(GYR[0], [0.0, 0.0, 9.8, 1.0]), ["acc", "4"]),
    ("update-mag-text", upd(GYR[0], ACC[0], "abc"), ["mag", "'abc'"]),
    ("update-gyr-strings", upd(["a", "b", "c"]), ["gyr", "'a'"]),
    ("update-dt-text", upd(dt_s="x"), ["dt_s", "'x'"]),
    ("update-no-rate-no-dt", lambda: coahrs.Observer(variant="paper").update(GYR[0], ACC[0]), ["dt_s", "rate_hz"]),
    ("process-gyr-n2", proc(gyr=GYR[:, :2]), ["gyr", "(20, 2)"]),
    ("process-acc-short", proc(acc=ACC[:-1]), ["acc", "19", "20"]),
    ("process-gyr-complex", proc(gyr=CPLX3), ["gyr", "complex"]),
    ("process-dt-short", proc(dt_s=np.full(N - 1, 0.01)), ["dt_s", "(19,)", "(20,)"]),
    ("process-dt-text", proc(dt_s="x"), ["dt_s", "'x'"]),
    ("process-dt-strings", proc(dt_s=np.full(N, "x")), ["dt_s", "<U1"]),
    # -- default_params, loop analysis -----------------------------------------------------
    ("default_params-variant", lambda: coahrs.default_params("fast"), ["variant", "'fast'"]),
    ("default_params-type", lambda: coahrs.default_params(5), ["variant", "5"]),
    ("crossover_hz-negative", lambda: coahrs.crossover_hz(k_sat=-1.0), ["k_sat", "-1"]),
    ("crossover_hz-boundary_layer-zero", lambda: coahrs.crossover_hz(boundary_layer=0.0), ["boundary_layer", "0"]),
    ("loop_gains-inclination", lambda: coahrs.loop_gains(inclination_deg=120.0), ["inclination_deg", "120"]),
    ("loop_gains-unknown-param", lambda: coahrs.loop_gains(foo=1), ["'foo'"]),
    # -- frames ----------------------------------------------------------------------------
    ("euler_from_quat-n3", lambda: coahrs.euler_from_quat(Q[:, :3]), ["quat", "(20, 3)"]),
    ("euler_from_quat-strings", lambda: coahrs.euler_from_quat(np.full((N, 4), "a")), ["quat"]),
    ("quat_from_euler-n4", lambda: coahrs.quat_from_euler(Q), ["euler", "(20, 4)"]),
    ("change_frame-unknown", lambda: coahrs.change_frame(Q, "NED", "XYZ"), ["'XYZ'"]),
    ("to_convention-unknown", lambda: coahrs.to_convention(Q, "bogus"), ["'bogus'"]),
    ("mag_reference-inclination", lambda: coahrs.mag_reference(120.0), ["inclination_deg", "120"]),
    ("mag_reference-frame", lambda: coahrs.mag_reference(60.0, frame="XYZ"), ["frame", "'XYZ'"]),
    ("inclination_from_data-acc-n2", lambda: coahrs.inclination_from_data(ACC[:, :2], MAG), ["acc", "(20, 2)"]),
    ("inclination_from_data-lengths", lambda: coahrs.inclination_from_data(ACC, MAG[:-1]), ["mag", "19", "20"]),
    # -- metrics ---------------------------------------------------------------------------
    ("attitude_errors-n3", lambda: coahrs.attitude_errors(Q[:, :3], Q), ["estimate", "(20, 3)"]),
    ("attitude_errors-lengths", lambda: coahrs.attitude_errors(Q, Q[:-1]), ["19", "20"]),
    ("error_summary-mask-length", lambda: coahrs.error_summary(Q, Q, mask=np.ones(N - 1, bool)), ["mask", "19"]),
    ("rmse_deg-mask-length", lambda: coahrs.rmse_deg(np.zeros(N), mask=np.ones(N - 1, bool)), ["mask", "19"]),
    # -- motion ----------------------------------------------------------------------------
    ("linear_acceleration-lengths", lambda: coahrs.linear_acceleration(Q, ACC[:-1]), ["acc", "19"]),
    ("linear_acceleration-in_frame", lambda: coahrs.linear_acceleration(Q, ACC, in_frame="body"),
     ["in_frame", "'body'"]),
    ("static_acceleration-rate-zero", lambda: coahrs.static_acceleration(ACC, rate_hz=0.0), ["rate_hz", "0.0"]),
    ("static_acceleration-window-nan", lambda: coahrs.static_acceleration(ACC, rate_hz=100.0, window_s=math.nan),
     ["window_s", "nan"]),
    ("dynamic_body_acceleration-no-rate", lambda: coahrs.dynamic_body_acceleration(ACC), ["rate_hz"]),
    ("odba-n2", lambda: coahrs.odba(ACC[:, :2]), ["dba", "(20, 2)"]),
    ("vedba-strings", lambda: coahrs.vedba(STR3), ["dba"]),
    # -- calibration -----------------------------------------------------------------------
    ("fit_mag_calibration-n2", lambda: calibration.fit_mag_calibration(MAG[:, :2]), ["mag", "(20, 2)"]),
    ("fit_mag_calibration-field_norm", lambda: calibration.fit_mag_calibration(MAG, field_norm=-1.0),
     ["field_norm", "-1.0"]),
    ("fit_mag_calibration-too-few", lambda: calibration.fit_mag_calibration(MAG), ["mag", "20"]),
]


def _params():
    for case in CASES:
        name, call, tokens, *mark = case
        yield pytest.param(call, tokens, id=name, marks=mark)


@pytest.mark.parametrize("call, tokens", list(_params()))
def test_bad_argument_raises_value_error_naming_it(call, tokens):
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning if hasattr(np, "exceptions")
                              else np.ComplexWarning)
        with pytest.raises(ValueError) as info:
            call()
    msg = str(info.value)
    missing = [t for t in tokens if t not in msg]
    assert not missing, f"message {msg!r} lacks {missing}"


def test_mag_calibration_of_the_wrong_kind_is_a_documented_type_error():
    # as_calibration documents TypeError for a value that is neither a calibration, a path nor a dict.
    with pytest.raises(TypeError, match="mag_calibration must be a MagCalibration.*got int"):
        coahrs.estimate(GYR, ACC, MAG, rate_hz=100.0, mag_calibration=5, variant="paper")


@pytest.mark.parametrize("variant", ["paper", "extended", "offline"])
def test_empty_input_gives_an_empty_result(variant):
    # Zero samples are not an error (the offline variant handles them explicitly): an empty result.
    quat = coahrs.estimate(np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 3)), rate_hz=100.0, variant=variant)
    assert quat.shape == (0, 4)


def test_numeric_strings_and_integers_are_converted():
    # Arrays of numbers in another dtype (ints, float32, numeric strings) are converted, not rejected.
    ref = coahrs.estimate(GYR, ACC, MAG, rate_hz=100.0, variant="paper")
    for g in (GYR.astype(np.float32).astype(np.float64), GYR.astype(str)):
        q = coahrs.estimate(g, ACC, MAG, rate_hz=100, variant="paper")
        assert q.shape == (N, 4) and np.all(np.isfinite(q))
    np.testing.assert_allclose(coahrs.estimate(GYR.astype(str), ACC, MAG, rate_hz=100.0, variant="paper"), ref, rtol=0, atol=1e-12)
