"""Left/right mirror augmentation (training data): FK of the mirrored pose is the
x-reflection of the original, left and right swapped; the virtual Vive signals and the
network targets mirror with it."""
import numpy as np

from virtooair.core import fk, quat, smpl
from virtooair.training.dataset import MIRROR_PERM

from ik.helpers import random_poses

X = np.array([-1.0, 1.0, 1.0])


def test_mirrored_pose_fk_is_the_x_reflection_with_sides_swapped():
    data = random_poses(50, seed=21)
    mir = data.mirrored()
    gpos, grot = fk.forward_kinematics(data.root, data.local)
    mpos, mrot = fk.forward_kinematics(mir.root, mir.local)
    perm = list(MIRROR_PERM)
    assert np.allclose(mpos, gpos[:, perm] * X, atol=1e-12)
    # global rotations mirror the same way: R' = M R M (M = diag(-1, 1, 1)) ⇔ (x, -y, -z, w)
    assert np.all(quat.geodesic_angle(mrot, grot[:, perm] * [1, -1, -1, 1]) < 1e-9)
    assert sorted(perm) == list(range(smpl.NUM_JOINTS)) and perm[smpl.J["left_wrist"]] == smpl.J["right_wrist"]


def test_mirrored_signals_are_reflected_devices():
    data = random_poses(20, seed=22)
    s, m = data.signals(), data.mirrored().signals()
    assert np.allclose(m.hmd_pos, s.hmd_pos * X, atol=1e-12)
    assert np.allclose(m.ctrl_pos[:, 0], s.ctrl_pos[:, 1] * X, atol=1e-12)   # left ↔ right
    assert np.allclose(m.ctrl_pos[:, 1], s.ctrl_pos[:, 0] * X, atol=1e-12)
    # a mirrored frame is a plausible frame: the same joint positions up to reflection
    assert np.allclose(np.linalg.norm(m.gpos - m.gpos[:, :1], axis=-1),
                       np.linalg.norm(s.gpos - s.gpos[:, :1], axis=-1)[:, list(MIRROR_PERM)], atol=1e-12)
