"""control/panoc.py: the alpaqa compile cache is shared safely (a lock per cache folder) and a
cached problem of the wrong size is a typed error naming the folder."""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from ompl_lqr.control import panoc
from ompl_lqr.errors import SolverError


def test_a_cached_problem_of_another_size_is_an_error_naming_the_folder(tmp_path):
    good = SimpleNamespace(num_variables=80, num_constraints=40)
    panoc._check_loaded(good, 80, 40, tmp_path, "nmpc_panoc")
    with pytest.raises(SolverError, match=f"{tmp_path}.*1397 variables.*expected 929"):
        panoc._check_loaded(SimpleNamespace(num_variables=1397, num_constraints=40), 929, 40, tmp_path, "nmpc_panoc")
