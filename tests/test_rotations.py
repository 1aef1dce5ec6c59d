"""The one ZYX rotation and rate matrix: batched and CasADi forms against the single-angle numpy
form, which tests/test_robot.py checks against pinocchio's rpy functions."""
import casadi as ca
import numpy as np
import pinocchio as pin

from ompl_lqr.model import rotations as rot


def test_batched_rotation_and_rate_matrix_equal_one_by_one(rng):
    eul = rng.uniform(-1.4, 1.4, size=(4, 5, 3))
    R, E = rot.rotation(eul), rot.rate_matrix(eul)
    assert R.shape == E.shape == (4, 5, 3, 3)
    for idx in np.ndindex(4, 5):
        # numpy's vectorised cos/sin may differ from libm's in the last bit: 1e-15, not equality
        np.testing.assert_allclose(R[idx], rot.rotation(eul[idx]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(E[idx], rot.rate_matrix(eul[idx]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(R[idx], pin.rpy.rpyToMatrix(eul[idx]), atol=1e-12)


def test_casadi_rotation_and_rate_matrix_equal_numpy(rng):
    for kind in (ca.SX, ca.MX):
        e = kind.sym("eul", 3)
        fun = ca.Function("re", [e], [rot.rotation(e), rot.rate_matrix(e)])
        for _ in range(5):
            eul = rng.uniform(-1.4, 1.4, size=3)
            R, E = (np.asarray(m, float) for m in fun(eul))
            np.testing.assert_allclose(R, rot.rotation(eul), rtol=0, atol=1e-15)
            np.testing.assert_allclose(E, rot.rate_matrix(eul), rtol=0, atol=1e-15)


def test_rotation_entries_are_the_rotation(rng):
    eul = rng.uniform(-1.4, 1.4, size=3)
    c, s = np.cos(eul), np.sin(eul)
    np.testing.assert_allclose(np.array(rot.rotation_entries(c[0], s[0], c[1], s[1], c[2], s[2])),
                               rot.rotation(eul), rtol=0, atol=1e-15)
    # and a plain reference: the product of the three elementary rotations
    np.testing.assert_allclose(rot.rotation(eul), rot._rz(eul[2]) @ rot._ry(eul[1]) @ rot._rx(eul[0]), atol=1e-15)


def test_euler_angles_at_gimbal_lock_keep_the_rotation():
    """At pitch = +-pi/2 exactly (the arm straight up / down) roll and yaw are one equivalent pair
    (roll 0): the angles give back the rotation to 1e-12, whatever the turn about the vertical.
    (Before: atan2 of the vanishing entries, off by up to 0.03.)"""
    from ompl_lqr.model.rotations import euler_from_rotation, rotation

    for pitch in (np.pi / 2, -np.pi / 2):
        for roll, yaw in ((0.0, 0.3), (0.7, -2.9), (-1.2, 1.1), (0.0, 0.0)):
            R = rotation(np.array([roll, pitch, yaw]))
            eul = euler_from_rotation(R)
            assert eul[0] == 0.0 and eul[1] == pitch
            np.testing.assert_allclose(rotation(eul), R, atol=1e-12)
    R = rotation(np.array([0.4, 1.2, -0.8]))                    # away from the lock: the usual angles
    np.testing.assert_allclose(euler_from_rotation(R), [0.4, 1.2, -0.8], atol=1e-12)
