"""Attitude input forms (rpy / quaternion / rotation vector) against scipy and the package's R."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pydantic import ValidationError

from ompl_lqr.model.rotations import rotation
from ompl_lqr.scene.attitude_input import AttitudeSpec


def test_the_three_forms_give_the_same_rotation():
    R = rotation(np.array([0.3, np.pi / 2, -1.0]))        # pitch = pi/2: any attitude is allowed
    quat = pin.Quaternion(R).coeffs()                       # x, y, z, w
    forms = [AttitudeSpec.model_validate([0.3, np.pi / 2, -1.0]),
             AttitudeSpec.model_validate({"rpy": [0.3, np.pi / 2, -1.0]}),
             AttitudeSpec.model_validate({"quaternion": quat.tolist()}),
             AttitudeSpec.model_validate({"rotation_vector": pin.log3(R).tolist()})]
    for spec in forms:
        assert np.allclose(spec.rotation(), R, atol=1e-12)


@pytest.mark.parametrize("value, message", [
    ({"rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]}, "exactly one"),
    ({}, "exactly one"),
    ({"quaternion": [0, 0, 0, 2]}, "unit length"),
    ({"rotation_vector": [0, "x", 0]}, "rotation_vector"),
    ({"euler": [0, 0, 0]}, "euler"),
    ([0, float("nan"), 0], "rpy"),
])
def test_bad_attitudes_name_the_problem(value, message):
    with pytest.raises(ValidationError, match=message):
        AttitudeSpec.model_validate(value)
