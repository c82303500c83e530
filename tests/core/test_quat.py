"""Quaternion maths against scipy.spatial.transform.Rotation on random inputs."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation as R

from virtooair.core import quat

RNG = np.random.default_rng(1234)


def rand_q(n: int) -> np.ndarray:
    return R.random(n, random_state=RNG.integers(1 << 31)).as_quat()  # scipy is (x, y, z, w)


def test_mul_matches_scipy_composition():
    a, b = rand_q(500), rand_q(500)
    ours = quat.mul(a, b)
    ref = (R.from_quat(a) * R.from_quat(b)).as_quat()
    assert np.allclose(np.abs(quat.dot(ours, ref)), 1.0, atol=1e-12)


def test_rotate_and_matrix_match_scipy():
    q = rand_q(500)
    v = RNG.normal(size=(500, 3))
    assert np.allclose(quat.rotate(q, v), R.from_quat(q).apply(v), atol=1e-12)
    assert np.allclose(quat.to_matrix(q), R.from_quat(q).as_matrix(), atol=1e-12)


def test_from_matrix_matches_scipy_and_is_canonical():
    q = rand_q(2000)
    m = R.from_quat(q).as_matrix()
    ours = quat.from_matrix(m)
    assert np.all(ours[:, 3] >= 0)
    assert np.allclose(np.abs(quat.dot(ours, q)), 1.0, atol=1e-12)
    # Near-180-degree rotations exercise the non-trace branches.
    for axis in np.eye(3):
        m180 = R.from_rotvec(axis * np.pi).as_matrix()
        assert np.allclose(np.abs(quat.dot(quat.from_matrix(m180), R.from_matrix(m180).as_quat())), 1.0)


def test_one_matrix_is_bit_identical_to_the_batch():
    """A single matrix takes a plain-float path (quat._from_one_matrix): every branch of
    Shepperd's choice, ties, non-orthonormal and degenerate matrices give the batch's bits."""
    ms = [R.from_quat(q).as_matrix() for q in rand_q(400)]
    ms += [R.from_rotvec(a * np.pi).as_matrix() for a in np.eye(3)]            # the three non-trace branches
    ms += [R.from_rotvec(a * t).as_matrix() for a in np.eye(3) for t in (0.0, np.pi / 2, 2.5)]
    ms += [np.eye(3), -np.eye(3), np.zeros((3, 3)), np.diag([1.0, 1.0, -1.0]),  # ties and the identity
           RNG.normal(size=(3, 3)), 3.0 * RNG.normal(size=(3, 3))]              # not rotations at all
    batch = quat.from_matrix(np.stack(ms))
    chosen = set()
    for m, want in zip(ms, batch, strict=True):
        got = quat.from_matrix(m)
        assert got.shape == (4,) and np.array_equal(got, want), (m, got, want)
        tr = np.trace(m)
        chosen.add(int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]])))
    assert chosen == {0, 1, 2, 3}
    nan = np.full((3, 3), np.nan)
    assert np.array_equal(quat.from_matrix(nan), quat.from_matrix(nan[None])[0], equal_nan=True)


def test_inverse_and_conj():
    q = rand_q(200)
    assert np.allclose(quat.inverse(q), R.from_quat(q).inv().as_quat() * np.sign(
        quat.dot(quat.inverse(q), R.from_quat(q).inv().as_quat()))[:, None], atol=1e-12)
    s = 3.0 * q
    assert np.allclose(quat.mul(s, quat.inverse(s)), quat.identity((200,)), atol=1e-12)


def test_rotvec_axis_angle_roundtrip():
    rv = RNG.normal(size=(300, 3))
    rv = rv / np.linalg.norm(rv, axis=1, keepdims=True) * RNG.uniform(0, np.pi, size=(300, 1))
    q = quat.from_rotvec(rv)
    assert np.allclose(np.abs(quat.dot(q, R.from_rotvec(rv).as_quat())), 1.0, atol=1e-12)
    assert np.allclose(quat.to_rotvec(q), R.from_quat(q).as_rotvec(), atol=1e-9)
    ang = np.linalg.norm(rv, axis=1)
    assert np.allclose(quat.from_axis_angle(rv, ang), q, atol=1e-12)
    assert np.allclose(quat.from_rotvec(np.array([1e-9, 0, 0])), [5e-10, 0, 0, 1], atol=1e-15)


def test_slerp_matches_scipy():
    from scipy.spatial.transform import Slerp
    a, b = rand_q(100), rand_q(100)
    t = RNG.uniform(size=100)
    for i in range(100):
        ref = Slerp([0, 1], R.from_quat([a[i], b[i]]))(t[i]).as_quat()
        assert abs(abs(quat.dot(quat.slerp(a[i], b[i], t[i]), ref)) - 1.0) < 1e-9
    assert np.allclose(quat.slerp(a, a, 0.3), a, atol=1e-12)  # degenerate arc


def test_geodesic_angle_matches_scipy_magnitude_and_is_stable():
    a, b = rand_q(1000), rand_q(1000)
    ref = (R.from_quat(a).inv() * R.from_quat(b)).magnitude()
    assert np.allclose(quat.geodesic_angle(a, b), ref, atol=1e-9)
    assert np.allclose(quat.geodesic_angle(a, -a), 0.0, atol=1e-12)  # double cover
    tiny = quat.mul(a, quat.from_rotvec(np.array([1e-7, 0, 0])))
    assert np.allclose(quat.geodesic_angle(a, tiny), 1e-7, rtol=1e-3)  # acos would give ~0 or 3e-4
    assert np.all(quat.geodesic_angle(a, b) <= np.pi)


def test_swing_twist_recomposes_and_twist_is_about_axis():
    q = rand_q(500)
    axis = RNG.normal(size=(500, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    swing, twist = quat.swing_twist(q, axis)
    assert np.allclose(np.abs(quat.dot(quat.mul(swing, twist), q)), 1.0, atol=1e-9)
    # twist's rotation axis is the given axis; swing leaves the axis' plane: swing axis ⟂ axis
    tv = quat.to_rotvec(twist)
    assert np.allclose(np.linalg.norm(np.cross(tv, axis), axis=1), 0.0, atol=1e-9)
    sv = quat.to_rotvec(swing)
    assert np.allclose(np.sum(sv * axis, axis=1), 0.0, atol=1e-9)
    # pure twist about the axis -> swing identity
    pure = R.from_rotvec(axis * 0.7).as_quat()
    s2, t2 = quat.swing_twist(pure, axis)
    assert np.allclose(quat.geodesic_angle(s2, quat.identity((500,))), 0.0, atol=1e-9)


def test_from_two_vectors_including_opposite():
    a = RNG.normal(size=(300, 3))
    b = RNG.normal(size=(300, 3))
    q = quat.from_two_vectors(a, b)
    bn = b / np.linalg.norm(b, axis=1, keepdims=True)
    an = a / np.linalg.norm(a, axis=1, keepdims=True)
    assert np.allclose(quat.rotate(q, an), bn, atol=1e-9)
    q180 = quat.from_two_vectors(an, -an)
    assert np.allclose(quat.rotate(q180, an), -an, atol=1e-9)
    assert np.allclose(quat.rotate(quat.from_two_vectors([1, 0, 0], [-1, 0, 0]), [1, 0, 0]), [-1, 0, 0])


def test_normalize_canonical_and_zero():
    q = rand_q(10) * -2.5
    n = quat.normalize(q)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    c = quat.canonical(n)
    assert np.all(c[:, 3] >= 0) and np.allclose(np.abs(quat.dot(c, n)), 1.0)
    assert np.array_equal(quat.normalize(np.zeros(4)), [0, 0, 0, 1])
    assert not quat.is_unit(np.array([0.0, 0, 0, 2]))
    assert not quat.is_unit(np.array([np.nan, 0, 0, 1]))


@pytest.mark.parametrize("shape", [(), (7,), (3, 5)])
def test_broadcasting_shapes(shape):
    q = quat.normalize(RNG.normal(size=shape + (4,)))
    v = RNG.normal(size=shape + (3,))
    assert quat.rotate(q, v).shape == shape + (3,)
    assert quat.to_matrix(q).shape == shape + (3, 3)
    assert quat.from_matrix(quat.to_matrix(q)).shape == shape + (4,)


def test_scalar_lerp_and_rotvec_match_the_batch_routines():
    from virtooair.core import scalar as S
    rng = np.random.default_rng(7)
    qs = quat.normalize(rng.normal(size=(200, 4)))
    qs[0] = (0.0, 0.0, 0.0, 1.0)                         # identity
    qs[1] = (0.0, 0.0, 0.0, -1.0)                        # the same, other sign
    qs[2] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 1e-10)
    want = quat.to_rotvec(qs)
    got = np.array([S.to_rotvec(tuple(q)) for q in qs.tolist()])
    np.testing.assert_allclose(got, want, atol=1e-12)
    a, b = (1.0, -2.0, 0.5), (3.0, 0.0, -1.5)
    assert S.lerp(a, b, 0.0) == a and S.lerp(a, b, 1.0) == b
    assert S.lerp(a, b, 0.25) == pytest.approx((1.5, -1.5, 0.0), abs=1e-15)
