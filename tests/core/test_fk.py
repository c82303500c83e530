import numpy as np
from scipy.spatial.transform import Rotation as R

from virtooair.core import fk, quat, smpl


def test_tree_is_topological_and_named():
    assert len(smpl.JOINT_NAMES) == len(smpl.PARENTS) == 24
    assert all(p < j for j, p in enumerate(smpl.PARENTS))
    assert smpl.JOINT_NAMES[smpl.PARENTS[smpl.J["left_wrist"]]] == "left_elbow"


def test_rest_pose_is_symmetric_adult():
    p = fk.rest_positions()
    for name in smpl.JOINT_NAMES:
        if name.startswith("left_"):
            mirror = p[smpl.J["right_" + name[5:]]] * [-1, 1, 1]
            assert np.allclose(p[smpl.J[name]], mirror)
    height = p[smpl.J["head"], 1] + smpl.HEAD_TOP_ABOVE_HEAD_JOINT + smpl.PELVIS_HEIGHT
    assert 1.6 < height < 1.8
    assert 1.3 < smpl.wrist_span() < 1.5


def test_fk_matches_matrix_chain_on_random_poses():
    rng = np.random.default_rng(5)
    n = 50
    local = R.random(n * 24, random_state=7).as_quat().reshape(n, 24, 4)
    root = rng.normal(size=(n, 3))
    gpos, grot = fk.forward_kinematics(root, local)
    # reference: 4x4 homogeneous matrices composed joint by joint with scipy
    for b in range(0, n, 10):
        mats = [None] * 24
        for j in range(24):
            m = np.eye(4)
            m[:3, :3] = R.from_quat(local[b, j]).as_matrix()
            m[:3, 3] = root[b] if j == 0 else smpl.DEFAULT_OFFSETS[j]
            mats[j] = m if j == 0 else mats[smpl.PARENTS[j]] @ m
            assert np.allclose(mats[j][:3, 3], gpos[b, j], atol=1e-12)
            assert np.allclose(mats[j][:3, :3], quat.to_matrix(grot[b, j]), atol=1e-12)
    assert np.allclose(fk.local_from_global(grot) * np.sign(quat.dot(fk.local_from_global(grot), local))[..., None],
                       local, atol=1e-12)


def test_bone_lengths_preserved():
    local = R.random(24, random_state=3).as_quat()
    gpos, _ = fk.forward_kinematics(np.zeros(3), local)
    for j in range(1, 24):
        assert np.isclose(np.linalg.norm(gpos[j] - gpos[smpl.PARENTS[j]]),
                          np.linalg.norm(smpl.DEFAULT_OFFSETS[j]))
