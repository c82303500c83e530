"""`virtooair train ik`: train the upper-body IK variants on mocap (CMU or any BVH folders), export ONNX."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import TYPE_CHECKING

from .. import exit_codes

if TYPE_CHECKING:
    from ..mocap.loader import ImportOptions
    from ..training.split import SplitFile

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train models (ik: upper-body IK, legs: lower body, on CMU mocap)")
    tsub = p.add_subparsers(dest="what", metavar="MODEL")
    ik = tsub.add_parser("ik", help="upper-body IK network (paper §3.2)")
    _add_common(ik, "paper,ensemble4,ensemble4r,ensemble4rh",
                "comma list of variants: paper, paper-heading, wide, mid, temporal3, world64, "
                "world128, ensemble4, ensemble4r, ensemble4rh, ensemble4rhb, deep96h (virtooair.training.ik.VARIANTS)",
                "where ik_upper.onnx / ik_upper_paper.onnx are written ('' = don't ship)", many_data=True)
    ik.add_argument("--fps", type=float, default=30.0,
                    help="resample every motion to this rate (dataset cache per rate)")
    ik.add_argument("--no-mirror", action="store_true", help="do not add the left/right mirrored training frames")
    add_import_options(ik)
    ik.set_defaults(func=_run_ik)
    legs = tsub.add_parser("legs", help="learned lower body from the devices and the camera legs")
    _add_common(legs, "residual256,direct256,residual128x3,nohistory",
                "comma list of variants: residual256, direct256, residual128x3, nohistory (residual256pos: with the "
                "position loss; gru256, gru256pos, gru256lost, gru256lostw: the recurrent ones, gru256lostw the "
                "one `make train` ships; gru256lostwc: 5 × the contact weight; gru256lostw2: two seeds' ensemble) "
                "(virtooair.training.learned_legs.VARIANTS)",
                "where lower_body.onnx is written ('' = don't ship)", many_data=True)
    add_import_options(legs)
    legs.add_argument("--passes", type=int, default=2, help="camera draws per training motion")
    legs.set_defaults(func=_run_legs)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _add_common(p: argparse.ArgumentParser, variants: str, variants_help: str, models_help: str,
                many_data: bool = False) -> None:
    """The options `train ik` and `train legs` share (the variants and where the shipped
    model goes differ in default and help; ``many_data``: --data may repeat)."""
    if many_data:
        p.add_argument("--data", type=Path, action="append", default=None,
                       help="mocap folder (CMU ASF/AMC, HDM05, any BVH); repeat to mix folders "
                            "(default ../shared/data/cmu)")
    else:
        p.add_argument("--data", type=Path, default=Path("../shared/data/cmu"), help="mocap folder (CMU ASF/AMC, BVH)")
    p.add_argument("--variants", default=variants, help=variants_help)
    p.add_argument("--out", type=Path, default=Path("out/train"), help="work folder (ONNX per variant, JSON)")
    p.add_argument("--models", default="models", help=models_help)
    p.add_argument("--cache", type=Path, default=Path(".cache/ik"), help="npz dataset cache folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=None, help="override every variant's epoch count")
    p.add_argument("--resume", action="store_true",
                   help="continue each variant from its checkpoint in --out (kept after Ctrl-C)")


def add_import_options(p: argparse.ArgumentParser) -> None:
    """How `train ik` / `eval ik` read folders that are not CMU's."""
    p.add_argument("--split", type=Path, default=None,
                   help="TOML: test/validation/train = [glob patterns] over the motions' paths "
                        "(default: CMU subjects; HDM05: bd trains, bk validates, mm is tested; other folders: "
                        "eval = all test, train = all train)")
    p.add_argument("--skeleton-map", type=Path, default=None,
                   help="TOML: SMPL joint = \"file joint\" for skeletons no built-in profile knows")
    p.add_argument("--units", choices=["m", "cm", "mm", "in", "ft"], default=None,
                   help="the BVH files' length unit (default: detected from the skeleton's height)")
    p.add_argument("--tpose-frame", type=_frame_index, default=None, metavar="N",
                   help="the frame (0 = the first) in which every file holds the rig's T-pose (or A-pose): "
                        "the retarget's reference (default: a leading T-pose frame, else the zero pose, "
                        "else the first frame for rigs with joint orients)")


def _frame_index(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a frame number (0 = the first frame)")
    return n


def import_options(args: argparse.Namespace) -> tuple[ImportOptions, SplitFile | None]:
    """(ImportOptions, SplitFile or None) from ``add_import_options``; bad files raise ValueError."""
    from ..mocap.loader import ImportOptions
    from ..mocap.profiles import load_skeleton_map
    from ..training.split import SplitFile
    smap = load_skeleton_map(args.skeleton_map) if args.skeleton_map else None
    split = SplitFile.load(args.split) if args.split else None
    return ImportOptions(smap, args.units, args.tpose_frame), split


def _run_ik(args: argparse.Namespace) -> int:
    from ..training import dataset, ik
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in ik.VARIANTS]
    if unknown:
        log.error("unknown variant(s) %s; known: %s", unknown, ", ".join(ik.VARIANTS))
        return exit_codes.CONFIG
    try:
        options, split = import_options(args)
        data = dataset.load_many(args.data or [Path("../shared/data/cmu")], args.cache, fps=args.fps,
                                 options=options)
    except (FileNotFoundError, ValueError, RuntimeError) as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    skipped = data.meta.get("skipped", [])
    log.info("data: %d frames, %d motions, %d files skipped", len(data), len(data.motion_ids), len(skipped))
    for f, why in skipped:
        log.info("skipped %s: %s", f, why)
    ship = Path(args.models) if args.models else None     # Path("") would be "." (the cwd)
    try:
        s = ik.run(data, names, args.out, seed=args.seed, epochs=args.epochs, ship_dir=ship,
                   mirror=not args.no_mirror, split_file=split, resume=args.resume)
    except RuntimeError as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    except KeyboardInterrupt as e:
        return _interrupted(e)
    for k, v in s["variants"].items():
        print(f"{k:>14}: best val {v['history']['best_val_deg']:.2f}° (epoch {v['history']['best_epoch']}), "
              f"{v['params']} params, |ORT−JAX| {v['ort_max_diff']:.1e}, {v['history']['seconds']:.0f} s, "
              f"demo frames out of reach {v['demo_reach_misses']}")
    print(f"shipped (lowest validation angle among those passing the demo reach gate): {s['best']}"
          + (f" → {ship}/ik_upper.onnx" if ship else ""))
    return 0


def _run_legs(args: argparse.Namespace) -> int:
    from ..training import learned_legs
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in learned_legs.VARIANTS]
    if not names or unknown:
        log.error("unknown variant(s) %s; known: %s", unknown, ", ".join(learned_legs.VARIANTS))
        return 2
    try:
        options, split = import_options(args)
        data = learned_legs.load_data(args.data or [Path("../shared/data/cmu")], args.cache, options=options)
    except (FileNotFoundError, ValueError, RuntimeError) as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    ship = Path(args.models) if args.models else None     # Path("") would be "." (the cwd)
    try:
        s = learned_legs.run(data, names, args.out, seed=args.seed, epochs=args.epochs, ship_dir=ship,
                           passes=args.passes, resume=args.resume, split_file=split)
    except RuntimeError as e:       # e.g. no training subjects in the folder
        log.error("%s", e)
        return exit_codes.CONFIG
    except KeyboardInterrupt as e:
        return _interrupted(e)
    for k, v in s["variants"].items():
        h = v["history"]
        cam, dev = v["val_deg_with_camera"] or float("nan"), v["val_deg_devices_only"] or float("nan")
        print(f"{k:>10}: best val {h['best_val_deg']:.2f}° (epoch {h['best_epoch']}; camera {cam:.2f}°, "
              f"devices only {dev:.2f}°), {v['params']} params, {v['bytes']} bytes, "
              f"|ORT−JAX| {v['ort_max_diff']:.1e}, {h['seconds']:.0f} s")
    print(f"best on validation: {s['best']}" + (f" → {ship}/lower_body.onnx" if ship else ""))
    return 0


def _interrupted(e: KeyboardInterrupt) -> int:
    """Ctrl-C: say where the last checkpoint is; exit 130 (the shell's code for SIGINT)."""
    log.error("%s", e if str(e) else "training interrupted")
    return exit_codes.INTERRUPTED
