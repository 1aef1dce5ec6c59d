"""StateMap: the planned <-> full map, against explicit index loops."""
import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.model.state_map import StateMap


def test_robot_base_embed_project_round_trip(astrobee, rng):
    lay = astrobee.layout
    x_fixed = rng.normal(size=lay.nx)
    m = StateMap.robot_base(lay, x_fixed)
    planned = rng.normal(size=(5, 12))
    full = m.embed(planned)
    for row, p in zip(full, planned):            # plain reference: element by element
        for j in range(lay.nx):
            expected = p[list(lay.base_states).index(j)] if j in lay.base_states else x_fixed[j]
            assert row[j] == expected
    np.testing.assert_array_equal(m.project(full), planned)
    u = rng.normal(size=(3, 6))
    fu = m.embed_inputs(u)
    np.testing.assert_array_equal(fu[:, :6], u)
    np.testing.assert_array_equal(fu[:, 6:], 0.0)
    np.testing.assert_array_equal(m.project_inputs(fu), u)
    assert not m.is_identity


def test_identity_and_errors():
    m = StateMap.identity(4, 2)
    assert m.is_identity
    x = np.arange(4.0)
    np.testing.assert_array_equal(m.embed(x), x)
    with pytest.raises(InputError, match="planned"):
        m.embed(np.zeros(3))
    with pytest.raises(InputError, match="states"):
        StateMap(np.array([0, 0]), np.arange(1), np.zeros(3), np.zeros(1))
