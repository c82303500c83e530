"""Bad input (issue 27, item 7): a headset below the floor — a wrong floor calibration, the
headset pushed through it.  The frames with spine3 below the floor are flagged DEGRADED, every
value stays finite, and the legs never pop (no leg joint moves more per frame, relative to the
pelvis, than twice a walk's largest step)."""
import numpy as np
from virtooair.config import FusionConfig
from virtooair.core import fk, smpl
from virtooair.fusion.compose import ComposedPose
from virtooair.fusion.learned_legs import LearnedLegs
from virtooair.fusion.lower_body import LEG, LowerBodyFuser
from virtooair.model_files import model_path
from virtooair.protocol.v1 import Flag, JointSource

from learned_legs.motions import walk

N = 450


def _legs_motion(root: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, list[int], np.ndarray]:
    """Per frame: the largest motion (m) of a leg joint relative to the pelvis since the last
    frame, the frames' flags, and how far the feet are below the pelvis (T, 2) (m)."""
    f = LowerBodyFuser(FusionConfig(), None, always=True, learned=LearnedLegs(model_path("lower_body.onnx"), 0.0))
    src = np.full(24, JointSource.LEARNED_IK, np.uint8)
    src[list(LEG)] = JointSource.FALLBACK
    rel, flags, feet = [], [], []
    for i in range(len(root)):
        o = f(ComposedPose(t_sample=10**9 + i * 11_111_111, root=root[i], quats=local[i].astype(np.float32),
                           src=src.copy(), conf=np.ones(24), flags=0))
        assert np.isfinite(o.root).all() and np.isfinite(o.quats).all()
        g, _ = fk.forward_kinematics(o.root[None], o.quats[None].astype(np.float64))
        rel.append(g[0] - g[0][0])
        flags.append(int(o.flags))
        feet.append(g[0][0, 1] - g[0][[smpl.J["left_foot"], smpl.J["right_foot"]], 1])
    d = np.linalg.norm(np.diff(np.array(rel), axis=0), axis=-1)[:, list(LEG)].max(axis=1)
    return d, flags, np.array(feet)


def test_a_headset_sinking_through_the_floor_is_flagged_and_never_pops():
    root, local = walk(N)
    walking, flags, standing = _legs_motion(root, local)
    assert not any(f & Flag.DEGRADED for f in flags)
    sunk = root.copy()
    sunk[:, 1] -= np.clip((np.arange(N) - 90) / 270, 0.0, 1.0) * 2.0    # 2 m down over 3 s: the head ends below
    moving, flags, feet = _legs_motion(sunk, local)
    s3_below = sunk[:, 1] + 0.35 < 0.0                                  # spine3 ~0.35 m above the root here
    assert all(flags[i] & Flag.DEGRADED for i in np.flatnonzero(s3_below)[1:])
    assert not any(f & Flag.DEGRADED for f in flags[:90])
    assert moving.max() < 2 * walking.max() + 0.01, (moving.max(), walking.max())
    assert standing.min() > 0.6              # walking, the feet are under the pelvis
