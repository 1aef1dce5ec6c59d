import numpy as np
import pytest

from _planning_world import OBSTACLE, checker, space
from ompl_lqr.errors import InputError
from ompl_lqr.planning.validity import PositionChecker, install


def _brute_segment_free(ck, a, b, n=2000):
    s = np.linspace(0, 1, n)[:, None]
    return bool(np.all(OBSTACLE.is_free(a + (b - a) * s)) and np.all((a + (b - a) * s)[:, :2] >= -1))


def test_resolution_is_finer_than_smallest_semi_axis():
    ck = checker()
    assert ck.resolution < OBSTACLE.smallest_semi_axis()
    with pytest.raises(InputError, match="tunnelling"):
        PositionChecker(OBSTACLE, resolution=0.5)


def test_segments_match_brute_force(rng):
    ck = checker()
    A = rng.uniform(-0.5, 2.5, (300, 3))
    B = rng.uniform(-0.5, 2.5, (300, 3))
    A[:, 2] = B[:, 2] = 0.0
    fast = ck.segments_free(A, B)
    ref = [_brute_segment_free(ck, a, b) for a, b in zip(A, B)]
    assert fast.tolist() == ref
    assert 0 < fast.sum() < len(fast)  # both outcomes were exercised


def test_tunnelling_segment_is_caught():
    ck = checker()
    assert not ck.motion_free([0.0, 1.0, 0, 0], [2.0, 1.0, 0, 0])  # straight through the ball
    assert ck.motion_free([0.0, 0.0, 0, 0], [2.0, 0.0, 0, 0])


def test_first_collision_matches_loop(rng):
    ck = checker()
    trajs = np.cumsum(rng.normal(scale=0.15, size=(40, 12, 4)), axis=1) + np.array([0.5, 0.5, 0, 0])
    first = ck.first_collision(trajs)
    for i, tr in enumerate(trajs):
        if not ck.states_free(tr[:1])[0]:
            assert first[i] == -1
            continue
        k_ref = next((k for k in range(11) if not ck.motion_free(tr[k], tr[k + 1])), 11)
        assert first[i] == k_ref
    assert ck.trajectories_free(trajs).tolist() == (first == 11).tolist()


def test_non_finite_and_outside_states_are_invalid():
    ck = checker()
    assert not ck.states_free(np.array([[np.nan, 0, 0, 0]]))[0]
    assert not ck.states_free(np.array([[5.0, 0, 0, 0]]))[0]
    assert not ck.motion_free([0, 0, 0, 0], [1e12, 0, 0, 0])


def test_ompl_checker_and_motion_validator_agree_with_numpy(rng):
    from ompl import geometric as og

    sp, ck = space(), checker()
    ss = og.SimpleSetup(sp.ompl_space())
    si = ss.getSpaceInformation()
    keep = install(si, sp, ck)
    for _ in range(50):
        a, b = sp.sample_uniform(rng), sp.sample_uniform(rng)
        sa, sb = sp.new_state(si, a), sp.new_state(si, b)
        assert si.isValid(sa) == bool(ck.states_free(a[None])[0])
        assert si.checkMotion(sa, sb) == ck.motion_free(a, b)
    assert keep[1].calls == 50


def test_time_free_checks_see_moving_keep_outs_at_the_start_time():
    """Moving keep-outs: the time-free checks (OMPL's, the smoothers') query them at the checker's
    start time; static keep-outs are queried without any time, as before."""
    from ompl_lqr.scene import EllipsoidSet, Motion
    sweep = EllipsoidSet.from_semi_axes([[0.0, 0.0, 0.0]], [0.3, 0.3, 0.3], motions=(Motion.constant_velocity([0.5, 0, 0]),))
    at = np.array([[1.5, 0.0, 0.0, 0.0]])              # where the centre is at t = 3 s
    assert not PositionChecker(sweep, (0, 1), start_time=3.0).states_free(at)[0]
    assert PositionChecker(sweep, (0, 1)).states_free(at)[0] and PositionChecker(sweep, (0, 1)).snapshot == 0.0
    assert checker().snapshot is None
    with pytest.raises(InputError, match="start_time"):
        PositionChecker(sweep, (0, 1), start_time=float("nan"))
