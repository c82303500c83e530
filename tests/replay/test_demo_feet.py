"""The embedded demo replayed through the real daemon processes (`virtooair replay --speed
max`): where both controllers are out of the default arm's reach the network leans the
chest back, which, hung from the headset, used to lift spine3 — and the body below it —
off the floor (issue 28).  The demo carries ground truth: while the truth's foot is
planted, the published one must stay on the floor too.

Whether the demo's own controllers leave the arms' reach depends on the model (the
network's spine3 places the shoulders), so the replayed copy moves both controllers
0.6 m further out in two stretches: out of reach whatever the model."""
import subprocess
import sys

import numpy as np
import pytest

import harness
from virtooair.core import fk, smpl
from virtooair.fusion.grounding import ANKLE_REST_HEIGHT, TOE_REST_HEIGHT
from virtooair.protocol import v1
from virtooair.session import load
from virtooair.sources.driver_replay import resolve

from .test_record_replay import ENV, _ports

pytestmark = pytest.mark.timeout(120)
J = smpl.J
PLANTED_M = 0.01        # the truth's ankle and toe this close to their standing heights: planted
MAX_FLOAT_M = 0.03      # the published foot may be at most this above the floor meanwhile
OUT_OF_REACH = v1.Flag.LEFT_OUT_OF_REACH | v1.Flag.RIGHT_OUT_OF_REACH


def _foot_heights(root: np.ndarray, quats: np.ndarray) -> np.ndarray:
    """(T, 2): each foot's height above the floor (y = 0, the demo's): its ankle or toe
    joint's, whichever is higher above where it stands."""
    g, _ = fk.forward_kinematics(root, quats)
    out = [np.maximum(g[:, J[f"{s}_ankle"], 1] - ANKLE_REST_HEIGHT, g[:, J[f"{s}_foot"], 1] - TOE_REST_HEIGHT)
           for s in ("left", "right")]
    return np.stack(out, axis=1)


def _out_of_reach_copy(path) -> None:
    """The demo with both controllers pushed 0.6 m further from the headset (horizontally)
    in samples 300–420 and 700–760."""
    from virtooair.session.writer import SessionWriter
    from virtooair.shm import layouts
    demo = load(resolve("demo"))
    samples = demo.samples.copy()
    for a, b in ((300, 420), (700, 760)):
        for dev in (layouts.LEFT, layouts.RIGHT):
            away = samples["dev_pos"][a:b, dev] - samples["dev_pos"][a:b, layouts.HMD]
            away[:, 1] = 0.0
            away /= np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-6)
            samples["dev_pos"][a:b, dev] += 0.6 * away
    with SessionWriter(path, demo.metadata, fsync="never") as w:
        if demo.config:
            w.write_config(demo.config)
        for t, calib in demo.calibrations:
            w.write_calibration(t, calib)
        for rec in samples:
            w.write_sample(rec)


def test_demo_feet_stay_on_the_floor_while_the_truth_is_planted(tmp_path):
    path = tmp_path / "demo_out_of_reach.vts"
    _out_of_reach_copy(path)
    session = load(path)
    ports = _ports()
    sub = harness.Subscriber(int(ports[3]))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "virtooair", "replay", str(path), "--speed", "max", *ports],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        poses = []
        while proc.poll() is None:
            poses += sub.frames(0.2)[0]
        poses += sub.frames(0.3)[0]
        _, err = proc.communicate(timeout=30)
    finally:
        sub.close()
    assert proc.returncode == 0, err
    poses = [f for f in poses if not f.flags & v1.Flag.STALE_INPUT]
    # --speed max is lossless: one published frame per sample, in order
    assert len(poses) == len(session.samples)
    root = np.array([f.root for f in poses], np.float64)
    quats = np.array([f.quats for f in poses], np.float64).reshape(-1, 24, 4)
    got = _foot_heights(root, quats)
    truth = _foot_heights(session.samples["gt_root"].astype(np.float64),
                          session.samples["gt_quats"].astype(np.float64))
    planted = truth < PLANTED_M
    oor = np.array([bool(f.flags & OUT_OF_REACH) for f in poses])
    # the case at issue: controllers out of reach while the truth stands
    assert (oor & planted.all(axis=1)).sum() >= 30
    assert planted.mean() > 0.5
    worst = int(np.argmax(np.where(planted, got, -np.inf).max(axis=1)))
    assert got[planted].max() <= MAX_FLOAT_M, (worst, got[worst], truth[worst], bool(oor[worst]))
