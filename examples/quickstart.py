#!/usr/bin/env python3
"""The main job on the shipped example: orientations, Euler angles and errors against a reference.

    python examples/quickstart.py [-o orientation.csv]

Runs the complementary observer (the extended variant, the default; default parameters) on the
60-s excerpt of BROAD trial 07 that ships with coahrs (Laidig et al. 2021, CC-BY-4.0), prints the
BROAD error table against the optical reference, and writes time, quaternion and roll/pitch/yaw
to a CSV file.
"""

import argparse
import sys

import coahrs
from coahrs.io import example_recording, write_orientation


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default="orientation.csv", help="CSV file to write (default: %(default)s)")
    args = ap.parse_args(argv)

    rec = example_recording()
    quat = coahrs.estimate(rec.gyr, rec.acc, rec.mag, rate_hz=rec.rate_hz, frame="ENU")

    s = coahrs.error_summary(quat, rec.reference, rec.mask)
    print(f"{rec.name}: {len(rec)} samples at {rec.rate_hz:.1f} Hz ({rec.duration_s:.0f} s)")
    print("error against the optical reference (RMSE over the movement samples, BROAD definitions):")
    print(f"  total {s.total:6.2f} deg   heading {s.heading:6.2f} deg   inclination {s.inclination:6.2f} deg")

    # Written to a temporary file and renamed, so a crash never leaves a half-written file.
    write_orientation(args.output, quat=quat, frame="ENU", rate_hz=rec.rate_hz)
    print(f"wrote {args.output} (ENU frame: time, quaternion [w, x, y, z], roll/pitch/yaw in degrees)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
