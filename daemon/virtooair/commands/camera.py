"""`virtooair camera background|probe`: record the empty scene; check the webcam."""
from __future__ import annotations

import argparse
import copy
import logging
import time
from pathlib import Path

from .. import config, exit_codes
from . import _config_args

log = logging.getLogger("virtooair")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("camera", help="camera tools: record the empty background, probe the device")
    csub = p.add_subparsers(dest="camera_cmd", metavar="ACTION")
    b = csub.add_parser("background", help="record the empty scene (step out of view first)")
    b.add_argument("--out", type=Path, help="where to save (default: legs.background_file)")
    b.add_argument("--seconds", type=float, default=2.0)
    b.add_argument("--delay", type=float, default=3.0, help="seconds to leave the view before recording")
    b.add_argument("--camera", type=int, default=0,
                   help="which of camera.devices (default 0; camera N>0 saves to legs.background_file's NAME-N.EXT)")
    _config_args.add(b)
    b.set_defaults(func=background)
    pr = csub.add_parser("probe", help="open the camera and report what it delivers")
    pr.add_argument("--seconds", type=float, default=2.0)
    pr.add_argument("--camera", type=int, default=0, help="which of camera.devices (default 0)")
    _config_args.add(pr)
    pr.set_defaults(func=probe)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _frames(args: argparse.Namespace, seconds: float):
    from ..sources.camera_base import CameraState
    from ..stages.base import StageConfigError
    from ..stages.camera import make_camera
    try:
        cfg = _config_args.load(args)
        cam = make_camera(cfg, index=getattr(args, "camera", 0))
    except (config.ConfigError, StageConfigError) as e:
        log.error("%s", e)
        return None, None
    cam.open()
    frames, end = [], time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            f = cam.read()
            if f is not None:
                frames.append(f)
            elif cam.state in (CameraState.FAILED, CameraState.ENDED):
                break
            else:
                time.sleep(min(max(cam.retry_in_s, 0.005), 0.2))
        status = copy.copy(cam.status)
    finally:
        cam.close()
    return cfg, (frames, status)


def background(args: argparse.Namespace) -> int:
    from ..camera_legs.vision.background import EmptySceneModel
    print(f"Step out of the camera's view: recording the empty scene in {args.delay:.0f} s ...", flush=True)
    time.sleep(max(0.0, args.delay))
    cfg, got = _frames(args, args.seconds)
    if got is None:
        return exit_codes.CONFIG
    frames, status = got
    file = config.background_file_for(cfg.legs.background_file, args.camera)
    out = args.out or (Path(file) if file else None)
    if out is None:
        log.error("no output: pass --out FILE or set legs.background_file")
        return exit_codes.CONFIG
    if len(frames) < 3:
        log.error("camera gave %d frame(s) (%s %s); need at least 3", len(frames), status.state.value, status.message)
        return exit_codes.FAIL
    try:
        model = EmptySceneModel.record([f.image for f in frames])
        out.parent.mkdir(parents=True, exist_ok=True)
        model.save(out)
    except (ValueError, OSError) as e:
        log.error("cannot save the background: %s", e)
        return exit_codes.FAIL
    print(f"saved the empty scene from {len(frames)} frames to {out}; set legs.background = \"recorded\" "
          f"and legs.background_file = \"{out}\"")
    return 0


def probe(args: argparse.Namespace) -> int:
    _, got = _frames(args, args.seconds)
    if got is None:
        return exit_codes.CONFIG
    frames, st = got
    span_s = (frames[-1].t_capture_ns - frames[0].t_capture_ns) * 1e-9 if frames else 0.0
    fps = (len(frames) - 1) / max(span_s, 1e-9) if len(frames) > 1 else 0
    print(f"state {st.state.value} {st.message}\nframes {len(frames)} ({fps:.1f} fps measured), "
          f"{st.width}x{st.height} @ {st.fps:g} {st.fourcc}, reconnects {st.reconnects}"
          + (f"\nsettings the device refused: {', '.join(st.unsupported)}" if st.unsupported else ""))
    return exit_codes.OK if frames else exit_codes.FAIL
