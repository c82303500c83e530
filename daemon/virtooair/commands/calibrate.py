"""`virtooair calibrate`: measure arm span and head height in a T-pose (paper §3.2.2).

Guided: with SteamVR running, stand in a T-pose and hold both triggers for a second; the
terminal says what is tracked and what to change.  Or enter measured values with
``--arm-span/--head-height``.  The result is validated (arm span 1.2–2.3 m) and written to
the user's calibration file, which the daemon loads at start.
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from .. import calibration as calib
from .. import config, exit_codes
from ..core import body_scale
from . import _config_args

log = logging.getLogger("virtooair")

INSTRUCTIONS = """Calibration (arm span and head height)
  1. Stand upright in the middle of the play area, looking straight ahead.
  2. Stretch both arms out to the sides, level with your shoulders, palms down (a T-pose).
  3. Hold BOTH triggers for 1 second and keep still.
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="measure arm span and head height in a T-pose (SteamVR), save per user")
    _config_args.add(p)
    p.add_argument("--arm-span", type=float, help="enter the arm span (m, controller to controller) instead")
    p.add_argument("--head-height", type=float, help="with --arm-span: headset height in a T-pose (m)")
    p.add_argument("--timeout", type=float, default=180.0, help="give up after this many seconds")
    p.add_argument("--dry-run", action="store_true", help="measure and print, do not write the file")
    p.add_argument("--show", action="store_true", help="print the current calibration and exit")
    p.set_defaults(func=main)


def guided(cfg: config.Config, timeout_s: float, vr: ModuleType | None = None,
           clock: Callable[[], int] = time.monotonic_ns, write: Callable[[str], object] = sys.stdout.write,
           sleep: Callable[[float], None] = time.sleep) -> calib.Calibration | None:
    """Poll SteamVR until the T-pose + triggers gesture gives a calibration (None on timeout)."""
    from ..fusion.compose import trackers_of
    from ..shm import layouts
    from ..sources.driver_openvr import OpenVRSource
    src = OpenVRSource(rate_hz=cfg.source.rate_hz, trackers=cfg.source.openvr.trackers, live_calibration=False,
                       user=cfg.daemon.user, retry_max_s=2.0, vr=vr, clock=clock)
    cal_state = calib.TriggerCalibrator(cfg.daemon.user, "openvr", floor_y=cfg.fusion.floor_y)
    src.open()
    write(INSTRUCTIONS)
    rec = np.zeros((), layouts.TRACKER_SAMPLE)
    t_end = clock() + int(timeout_s * 1e9)
    last_line = ""
    period = 1.0 / cfg.source.rate_hz
    try:
        while clock() < t_end:
            now = clock()
            got = src.read(rec, now)
            if src.system is None:
                line = f"waiting for SteamVR ({src.error or src.state}) — start SteamVR"
            elif got:
                v = rec["dev_valid"]
                both = bool(rec["buttons"][1] & rec["buttons"][2] & layouts.BUTTON_TRIGGER)
                pos = rec["dev_pos"]
                cal = cal_state.feed(int(rec["t_sample"]), both,
                                     pos[0].copy() if v[0] else None, pos[1].copy() if v[1] else None,
                                     pos[2].copy() if v[2] else None,
                                     hmd_rot=rec["dev_rot"][0].copy() if v[0] else None, trackers=trackers_of(rec))
                if cal is not None:
                    write("\n")
                    return cal
                missing = [n for n, k in (("headset", 0), ("left controller", 1), ("right controller", 2)) if not v[k]]
                span = float(np.linalg.norm(pos[1] - pos[2])) if v[1] and v[2] else float("nan")
                if missing:
                    line = "not tracked: " + ", ".join(missing)
                elif cal_state.holding:
                    line = f"hold still… span {span:.3f} m"
                elif both and cal_state.last_problem:
                    line = cal_state.last_problem
                else:
                    line = f"ready: span now {span:.2f} m — T-pose, then hold both triggers"
            else:
                line = last_line
            if line != last_line:
                write(f"\r{line:<78}")
                last_line = line
            sleep(period)
    finally:
        src.close()
    write("\n")
    return None


def main(args: argparse.Namespace) -> int:
    cfg, code = _config_args.resolve(args)
    if cfg is None:
        return code
    path = calib.resolve_path(cfg.calibration.file, cfg.daemon.user)
    if args.show:
        try:
            c = calib.load(path)
        except calib.CalibrationError as e:
            print(e)
            return exit_codes.FAIL
        print(f"{path}: arm span {c.arm_span:.3f} m, head height {c.head_height:.3f} m "
              f"(measured {c.measured_at or '?'}, {c.source or '?'}); "
              f"{body_scale.describe(body_scale.from_calibration(c.arm_span, c.head_height))}")
        return 0
    if args.arm_span is not None:
        if args.head_height is None:
            print("--arm-span needs --head-height (the headset's height above the floor in a T-pose, m)")
            return exit_codes.CONFIG
        cal = calib.Calibration(args.arm_span, args.head_height, cfg.daemon.user, source="manual")
        try:
            cal.validate("--arm-span/--head-height")
        except calib.CalibrationError as e:
            print(e)
            return exit_codes.CONFIG
    else:
        got = guided(cfg, args.timeout)
        if got is None:
            print(f"no calibration after {args.timeout:.0f} s (run `virtooair doctor` to see what is missing)")
            return exit_codes.FAIL
        cal = got
    print(f"arm span {cal.arm_span:.3f} m, head height {cal.head_height:.3f} m; "
          f"{body_scale.describe(body_scale.from_calibration(cal.arm_span, cal.head_height))}")
    for role, off in cal.trackers.items():
        print(f"tracker {role}: {100 * float(np.linalg.norm(off['pos'])):.1f} cm from its joint")
    for problem in cal.problems:
        print(f"warning: {problem}")
    if args.dry_run:
        return 0
    try:
        calib.save(cal, Path(path))
    except (OSError, calib.CalibrationError) as e:
        print(f"cannot write {path}: {e}")
        return exit_codes.FAIL
    print(f"saved {path}; the daemon loads it at start (a running one: T-pose + both triggers re-calibrates)")
    return 0
