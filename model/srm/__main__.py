"""``python -m model.srm envelope [--write]``: print (and store) the default motor's envelope."""

from __future__ import annotations

import argparse

from model.srm.envelope import envelope, write_default_envelope
from model.srm.params import _profile_data, default_motor


def main() -> None:
    """Command line entry point."""
    ap = argparse.ArgumentParser(prog="python -m model.srm", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    env_p = sub.add_parser("envelope", help="torque-speed envelope of the default motor")
    env_p.add_argument("--write", action="store_true", help="store it in default_motor.json")
    args = ap.parse_args()
    if args.command == "envelope":
        if args.write:
            print(f"wrote {write_default_envelope()}")
            _profile_data.cache_clear()
            envelope.cache_clear()
        env = envelope(default_motor())
        print(f"base speed {env.base_speed:.1f} rad/s, standstill {env.standstill_torque:.3f} N m")
        for w, a, b in zip(env.speeds, env.motoring, env.braking, strict=True):
            print(f"{w:9.1f} rad/s  motoring {a:7.3f} N m  braking {b:7.3f} N m")


if __name__ == "__main__":
    main()
