#!/usr/bin/env python3
"""Write the seed corpus of core/fuzz/fuzz_observer.c into core/fuzz/corpus/ (deterministic).

Each seed is a small, valid input in the harness's format (see the comment at the top of
fuzz_observer.c) built from quantised fields only, so that the same files serve the double and
the float harness: a rest, a rotation with and without magnetometer, the extended variant with
rest detection and bias, a magnetic disturbance that becomes the new field, hard-iron tracking,
an initial quaternion and a parameter change at the split. The fuzzer starts from these and
mutates them (raw reals, NaN, Inf, huge and negative dt come from its mutations).

    python3 core/fuzz/make_corpus.py [OUTDIR]        # the seeds (default: core/fuzz/corpus)
    python3 core/fuzz/make_corpus.py --regressions   # the hand-made reproducers in core/fuzz/regressions

Raw reals are written little-endian, as the harness reads them on x86-64 and AArch64.
"""

import math
import struct
import sys
from pathlib import Path

G = 9.81
FIELD = 48.0  # µT
INCL = math.radians(60.0)

# Field indices of fz_fields[] in fuzz_observer.c (selector byte; bit 7 would make it raw), in the
# table's order: new fields are appended there and here.
F = {name: i for i, name in enumerate(
    "frame k_sat0 k_sat1 k_sat2 k_lin0 k_lin1 k_lin2 boundary_layer lma_lambda lma_alpha lma_iterations "
    "mag_weight mag_inclination mag_inclination_from_data mount_gyr mount_acc mount_mag variant "
    "acc_filter_tau acc_rejection acc_rejection_norm acc_rejection_gyr bias_at_rest rest_gyr_th rest_acc_th "
    "rest_min_time rest_filter_tau bias_rest_tau bias_in_motion bias_gain bias_max mag_rejection mag_norm_tol "
    "mag_dip_tol mag_ref_tau mag_disturbed_gain mag_recover_time mag_new_field_time mag_hard_iron_tracking "
    "mag_hard_iron_tau mag_hard_iron_min_spread mag_hard_iron_max_error mag_hard_iron_max_residual gyr_range max_dt "
    "bias_gain_head warmup_k_lin_head warmup_bias_gain_head bias_acc_tol init_time bias_sigma_motion bias_forgetting_time bias_sigma_init acc_filter_tau_clean acc_clean_tol"
    .split())}
REPEATS = [1, 1, 2, 4, 16, 64, 128, 256]


def i16(x, scale):
    return struct.pack("<h", max(-32768, min(32767, round(x * scale))))


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def rotate_inv(q, v):
    """Rᵀ(q) v: an earth vector in sensor axes (q rotates sensor to earth)."""
    w, x, y, z = q
    qc = (w, -x, -y, -z)
    r = quat_mul(quat_mul(qc, (0.0, *v)), q)
    return r[1:]


def exp_rotvec(rv):
    a = math.sqrt(sum(c * c for c in rv))
    if a < 1e-12:
        return (1.0, 0.5 * rv[0], 0.5 * rv[1], 0.5 * rv[2])
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), s * rv[0], s * rv[1], s * rv[2])


def sample(gyr, acc, mag, dt, repeat=1):
    """One record: quantised gyr/acc/mag (mag None: NULL), dt in 1/1024 s, repeated."""
    rep_bits = REPEATS.index(repeat) if repeat != 1 else 0
    h = (8 if mag is None else 0) | (rep_bits << 5)
    out = bytes([h]) + b"".join(i16(c, 4096) for c in gyr) + b"".join(i16(c, 1024) for c in acc)
    if mag is not None:
        out += b"".join(i16(c, 512) for c in mag)
    return out + bytes([max(0, min(255, round(dt * 1024)))])


def earth_refs(enu):
    if enu:
        return (0.0, 0.0, G), (0.0, FIELD * math.cos(INCL), -FIELD * math.sin(INCL))
    return (0.0, 0.0, -G), (FIELD * math.cos(INCL), 0.0, FIELD * math.sin(INCL))


def motion(n, dt, enu, rate, with_mag=True, bias=(0.0, 0.0, 0.0), hard_iron=(0.0, 0.0, 0.0), q=None):
    """n samples of a body turning at `rate(k)` (rad/s, body axes) from attitude q."""
    acc_e, mag_e = earth_refs(enu)
    q = q or (1.0, 0.0, 0.0, 0.0)
    out = b""
    for k in range(n):
        w = rate(k)
        q = quat_mul(q, exp_rotvec([c * dt for c in w]))
        acc = rotate_inv(q, acc_e)
        mag = [m + h for m, h in zip(rotate_inv(q, mag_e), hard_iron)] if with_mag else None
        out += sample([a + b for a, b in zip(w, bias)], acc, mag, dt)
    return out, q


def header(cfg, edits=(), quat0=b"", edits2=None, split=128, plan=0x0123456789ABCDEF):
    """cfg byte, parameter edits [(name, value)], quat0 bytes, optional second edits, split, plan."""
    def pack(edits):
        # A mapped value: u16 into the field's valid range; a mounting rotation: its quaternion (4 × int16).
        out = bytes([len(edits)])
        for name, u in edits:
            if isinstance(u, bytes):  # a raw value (selector bit 7): the real's own bytes
                out += bytes([F[name] | 0x80]) + u
                continue
            out += bytes([F[name]]) + (struct.pack("<4h", *u) if isinstance(u, tuple) else struct.pack("<H", u))
        return out

    out = bytes([cfg]) + pack(edits) + quat0
    if edits2 is not None:
        out += pack(edits2)
    return out + bytes([split]) + struct.pack("<Q", plan)


def seeds():
    dt = 10 / 1024  # ≈ 100 Hz
    acc_ned, mag_ned = earth_refs(False)
    acc_enu, mag_enu = earth_refs(True)
    yield "paper_rest_ned", header(0) + sample((0, 0, 0), acc_ned, mag_ned, dt, 256)
    body, _ = motion(300, dt, False, lambda k: (0.8 * math.sin(0.02 * k), 0.5, -0.3 * math.cos(0.03 * k)))
    yield "paper_rotation_ned", header(0, split=90) + body
    body, _ = motion(200, dt, True, lambda k: (0.2, -0.6, 0.9), with_mag=False)
    yield "paper_rotation_enu_6d", header(2) + body
    rest = sample((0.01, -0.02, 0.005), acc_ned, mag_ned, dt, 256) * 2
    body, _ = motion(200, dt, False, lambda k: (0.5, 0.2, 1.0), bias=(0.01, -0.02, 0.005))
    yield "extended_rest_bias_ned", header(1, split=200) + rest + body
    # Magnetic disturbance lasting 64 s at 4 Hz: rejected first, then accepted as the new field.
    slow = 255 / 1024
    disturbed = [1.4 * c for c in mag_enu]
    yield "extended_mag_new_field_enu", (header(3, [("mag_new_field_time", 20000)]) +
                                        sample((0, 0, 0), acc_enu, mag_enu, slow, 16) +
                                        sample((0, 0, 0), acc_enu, disturbed, slow, 256) +
                                        sample((0, 0, 0), acc_enu, disturbed, slow, 16))
    body, _ = motion(400, 20 / 1024, False,
                     lambda k: (1.5 * math.sin(0.05 * k), 1.2 * math.cos(0.031 * k), 0.9),
                     hard_iron=(12.0, -7.0, 5.0))
    yield "extended_hard_iron_ned", header(1, [("mag_hard_iron_tracking", 1), ("mag_hard_iron_tau", 40000)]) + body
    # Initial quaternion (mode 6: int16 / 2^14) and a parameter change at the split (cfg bit 5).
    q0 = b"".join(struct.pack("<h", v) for v in (16384, 2000, -3000, 1000))
    body, _ = motion(200, dt, False, lambda k: (0.3, 0.0, -0.4))
    yield "paper_quat0_set_params", header(0x20 | (6 << 2), [("k_lin0", 40000), ("lma_iterations", 2)], q0,
                                           [("variant", 1), ("acc_rejection", 1)], split=100) + body
    # Extended, acc rejection and filter off, mounting rotations, mag NULL half the time.
    body = b""
    for k in range(120):
        body += sample((0.1, 0.2, 0.3), acc_ned, None if k % 2 else mag_ned, dt)
    turn = (11585, 0, 11585, 0)  # 90° about y
    yield "extended_mount_mixed_mag", header(1, [("mount_acc", turn), ("mount_gyr", turn), ("acc_filter_tau", 0),
                                                 ("acc_rejection", 1)]) + body


def raw_sample(gyr, acc, mag, dt, raw_gyr=None, raw_dt=None, real="<d"):
    """A record with a raw gyr (3 reals) and/or raw dt (1 real); `real`: "<d" double, "<f" float."""
    h = (1 if raw_gyr is not None else 0) | (16 if raw_dt is not None else 0)
    out = bytes([h])
    out += (b"".join(struct.pack(real, c) for c in raw_gyr) if raw_gyr is not None
            else b"".join(i16(c, 4096) for c in gyr))
    out += b"".join(i16(c, 1024) for c in acc) + b"".join(i16(c, 512) for c in mag)
    return out + (struct.pack(real, raw_dt) if raw_dt is not None else bytes([round(dt * 1024)]))


def regressions():
    """Hand-made reproducers of bugs found with the harness (see regressions/README.md)."""
    dt = 10 / 1024
    acc, mag = earth_refs(False)
    rest = sample((0, 0, 0), acc, mag, dt)
    # max_dt 0 (no limit), raw accelerometer, never at rest; then one finite but huge dt while the
    # inclination error is exactly zero: the bias integrator's gain 2·bias_gain·dt overflows to
    # Inf and Inf·0 = NaN passes the clamp to ±bias_max.
    edits = [("max_dt", 0), ("acc_filter_tau", 0), ("rest_gyr_th", 0)]
    for real, huge, tag in (("<d", 1e308, "double"), ("<f", 3e38, "float")):
        yield (f"extended_nan_bias_huge_dt_{tag}",
               header(1, edits) + rest + raw_sample((0, 0, 0), acc, mag, dt, raw_dt=huge, real=real) + rest)
    # One finite gyro reading whose squared deviation overflows (|ω| > ~1.3e154 rad/s; float:
    # ~1.8e19) while ω·dt still gives a finite rotation: rest_dev[0] becomes Inf, then NaN for good.
    for real, huge, tag in (("<d", 5e154, "double"), ("<f", 5e19, "float")):
        yield (f"extended_rest_dev_nan_huge_gyr_{tag}",
               header(1) + rest + raw_sample(None, acc, mag, dt, raw_gyr=(huge, 0.0, 0.0), real=real) + rest * 3)


def regressions_acc_filter():
    """acc_filter_tau 3 ms at 100 Hz (dt ≈ 3.3 τ, where tan(π f_c dt) < 0): the Butterworth
    coefficients for that step are unstable, and the filter is no longer restarted on every
    such step, so the filtered gravity diverges to Inf, then NaN."""
    dt = 10 / 1024
    acc, mag = earth_refs(False)
    u = round(math.log(3.0) / math.log(1e7) * 65535)  # fz_map: 1e-3 · 1e7^(u/65535) s = 3 ms
    yield "extended_acc_filter_unstable", (header(1, [("acc_filter_tau", u)]) +
                                           sample((0, 0.01, 0), acc, mag, dt, 256) * 4)


def regressions_acc_filter_tiny_tau():
    """acc_filter_tau subnormal (valid: the range is [0, 1e4] s): the corner frequency √2/(2πτ)
    overflows to Inf, and π·f_c·dt = Inf made the Butterworth coefficients tan(Inf) = NaN on the
    first filtered sample (found by an explore run, issue 12)."""
    dt = 10 / 1024
    acc, mag = earth_refs(False)
    for real, tiny, tag in (("<d", 5e-324, "double"), ("<f", 1e-45, "float")):
        yield (f"extended_acc_filter_tiny_tau_nan_{tag}",
               header(1, [("acc_filter_tau", struct.pack(real, tiny))]) + sample((0, 0.01, 0), acc, mag, dt, 16))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--regressions":
        out = Path(__file__).resolve().parent / "regressions"
        items = [*regressions(), *regressions_acc_filter(), *regressions_acc_filter_tiny_tau()]
    else:
        out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "corpus"
        items = seeds()
    out.mkdir(parents=True, exist_ok=True)
    for name, data in items:
        (out / name).write_bytes(data)
        print(f"{out / name}: {len(data)} bytes")


if __name__ == "__main__":
    main()
