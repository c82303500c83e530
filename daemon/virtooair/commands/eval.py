"""`virtooair eval <what>`: accuracy evaluations on held-out data.

Each evaluation is a module ``virtooair.evaluation.<name>``; this command only wires
its sub-command (add ``legs`` etc. by adding a ``_register_<name>`` here).
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import TYPE_CHECKING

from .. import exit_codes, native

if TYPE_CHECKING:
    from ..ik.ccd import Solve

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="accuracy evaluations (ik: the paper's Table 1)")
    esub = p.add_subparsers(dest="what", metavar="EVAL")
    _register_ik(esub)
    _register_legs(esub)
    _register_body(esub)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _register_ik(esub: argparse._SubParsersAction) -> None:
    ik = esub.add_parser("ik", help="upper-body IK: Limb, CCD, FABRIK, learned (+CCD) on held-out mocap "
                                    "(CMU test subjects, HDM05's held-out actor)")
    ik.add_argument("--data", type=Path, default=Path("../shared/data/cmu"), help="mocap folder")
    ik.add_argument("--subjects", default="1-30", help="CMU test subjects, e.g. 1-30 or 1,2,5-9 (CMU-named motions)")
    ik.add_argument("--out", type=Path, default=Path("out/eval"), help="folder for eval_ik.json / eval_ik.md")
    ik.add_argument("--model", type=Path, default=Path("models/ik_upper.onnx"), help="best model")
    ik.add_argument("--paper-model", type=Path, default=Path("models/ik_upper_paper.onnx"))
    ik.add_argument("--cache", type=Path, default=Path(".cache/ik"))
    ik.add_argument("--stride", type=int, default=1, help="use every n-th frame (quick looks)")
    ik.add_argument("--scaled", type=float, default=0.15, metavar="SPREAD",
                    help="also evaluate on bodies with every limb scaled by U(1−SPREAD, 1+SPREAD), one per "
                         "motion (0 = skip)")
    ik.add_argument("--compiled", choices=["auto", "on", "off"], default="auto",
                    help="CCD in the compiled library (as [hot_path] compiled; off: the Python reference)")
    from .train import add_import_options
    add_import_options(ik)
    ik.set_defaults(func=_run_ik)


def _register_legs(esub: argparse._SubParsersAction) -> None:
    from ..evaluation import legs as evlegs
    from ..evaluation import legs_images
    from .train import add_import_options
    p = esub.add_parser("legs", help="lower-body solver on held-out mocap (CMU test subjects, HDM05's held-out "
                                     "actor) through random virtual cameras "
                                     "(--images DIR: the camera path on photographs with 3-D ground truth)")
    evlegs.add_arguments(p)
    add_import_options(p)
    legs_images.add_arguments(p)
    p.set_defaults(func=lambda a: legs_images.main(a) if a.images is not None else evlegs.main(a))


def _register_body(esub: argparse._SubParsersAction) -> None:
    from ..evaluation import body
    p = esub.add_parser("body", help="the whole published body (learned upper body + CCD, lower body, cameras, "
                                     "trackers, grounding) through the daemon's code on CMU test subjects")
    body.add_arguments(p)
    p.set_defaults(func=body.main)


def _ccd_solve(mode: str) -> tuple[Solve, str]:
    """(``ccd.solve`` or its compiled twin, which) as ``--compiled`` asks."""
    from ..ik import ccd
    lib = native.load(mode)
    if lib is None:
        return ccd.solve, "python"
    from ..native.upper import CompiledCCD
    return CompiledCCD(lib).solve, "compiled"


def _run_ik(args: argparse.Namespace) -> int:
    from ..evaluation import ik as evik
    from ..upper_body.onnx_model import IKModel, IKModelError
    from .train import import_options
    try:
        options, split = import_options(args)
        data = evik.test_data(args.data, args.cache, args.subjects, options, split)
    except (FileNotFoundError, ValueError) as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    if len(data) == 0:
        log.error("no test frames under %s (subjects %s, split %s)", args.data, args.subjects, args.split)
        return exit_codes.CONFIG
    try:
        best_name = IKModel(args.model, warmup=0).variant
        paper_name = IKModel(args.paper_model, warmup=0).variant
    except IKModelError as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    models = {paper_name: args.paper_model}
    if best_name != paper_name:
        models[best_name] = args.model
    try:
        solve, which = _ccd_solve(args.compiled)
    except native.NativeUnavailable as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    try:
        res = evik.evaluate(data, models, best=best_name, paper=paper_name, stride=args.stride, solve=solve)
        if args.scaled > 0:
            res["scaled"] = evik.evaluate_scaled(data, models, best=best_name, paper=paper_name, stride=args.stride,
                                                 spread=args.scaled, solve=solve)
    except (IKModelError, ValueError) as e:
        log.error("%s", e)
        return exit_codes.CONFIG
    res["ccd"] = which
    res["skipped_files"] = data.meta.get("skipped", [])
    print(evik.terminal(res))
    if res["skipped_files"]:
        print(f"\n{len(res['skipped_files'])} file(s) skipped (reasons in eval_ik.json \"skipped_files\"), e.g. "
              f"{res['skipped_files'][0][0]}: {res['skipped_files'][0][1]}")
    j, m = evik.write(res, args.out)
    print(f"\nwrote {j} and {m}")
    return 0

