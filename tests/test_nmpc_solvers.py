"""The nonlinear MPC's solver back-ends (control/nmpc_solvers.py): the name table, defaults,
formulation checks, option merging, the fallback."""
import numpy as np
import pytest

from ompl_lqr.control import make_controller
from ompl_lqr.control.nmpc import VARIANTS
from ompl_lqr.control.nmpc_solvers import (SOLVERS, AlpaqaPlugin, Ipopt, Panoc, RtiSqpmethod, SolverSettings,
                                           SqpHpipm, make_backend, merge_options)
from ompl_lqr.control.ocp import OcpSpec, multiple_shooting
from ompl_lqr.control.step_function import rk4_function
from ompl_lqr.errors import InputError
from _nmpc_world import KEEP, LIMITS, drag_dynamics, drag_plant

# the documented table (docs/nmpc.md): name -> (formulation, back-end, default tolerance)
DOCUMENTED = {"nmpc": ("ss", "alpaqa", 1e-2), "nmpc-alpaqa-plugin": ("ss", "alpaqa-plugin", 1e-3),
              "nmpc-ipopt": ("ss", "ipopt", 1e-6), "nmpc-ms": ("ms", "sqp", 1e-4), "nmpc-rti": ("ms", "rti", 1e-6),
              "nmpc-rti-sqpmethod": ("ms", "rti-sqpmethod", 1e-6), "nmpc-ms-ipopt": ("ms", "ipopt", 1e-6),
              "nmpc-ms-fatrop": ("ms", "fatrop", 1e-6)}


def test_every_registered_name_builds_its_documented_backend():
    plant = drag_plant()
    assert set(VARIANTS) == set(DOCUMENTED)
    for name, (form, solver, tol) in DOCUMENTED.items():
        ctrl = make_controller(name, plant, dynamics=drag_dynamics(), keepouts=KEEP, limits=LIMITS, compiled=False)
        assert ctrl.formulation == form and ctrl.backend.tol == tol, name
        # without the compiled problem PANOC hands over to the plugin, keeping its own tolerance
        assert ctrl.solver == ("alpaqa-plugin" if solver == "alpaqa" else solver), name
        assert ctrl.backend.one_iteration == (solver in ("rti", "rti-sqpmethod")), name


def test_formulation_and_name_errors_are_typed():
    plant = drag_plant()
    kw = dict(dynamics=drag_dynamics(), keepouts=KEEP, limits=LIMITS, compiled=False)
    for solver, form in (("alpaqa-plugin", "ms"), ("fatrop", "ss"), ("sqp", "ss"), ("rti", "ss")):
        with pytest.raises(InputError) as err:
            make_controller("nmpc-ipopt", plant, solver=solver, formulation=form, **kw)
        assert err.value.field == "solver" and err.value.value == solver
    with pytest.raises(InputError, match="expected one of"):
        make_controller("nmpc", plant, solver="snopt", **kw)
    with pytest.raises(InputError, match="formulation"):
        make_controller("nmpc", plant, formulation="collocation", **kw)
    assert make_controller("nmpc-ipopt", plant, formulation="ms", **kw).backend.step_order("ms") == 1


def test_backend_defaults_and_step_orders():
    s = SolverSettings()
    assert set(SOLVERS) == {"alpaqa", "alpaqa-plugin", "ipopt", "sqp", "rti", "rti-sqpmethod", "fatrop"}
    assert Ipopt(s).step_order("ss") == 2 and Ipopt(s).step_order("ms") == 1
    assert all(make_backend(n, s).step_order("ms") == 1 for n in ("sqp", "rti", "rti-sqpmethod"))
    assert make_backend("fatrop", s).step_order("ms") == 2     # exact Hessian: needs the second derivatives
    assert AlpaqaPlugin(s).step_order("ss") == 2
    assert SqpHpipm(SolverSettings(tol=3e-5)).tol == 3e-5
    fb = Panoc(SolverSettings(max_iter=7)).fallback_backend()
    assert isinstance(fb, AlpaqaPlugin) and fb.tol == 1e-2 and fb.settings.max_iter == 7
    assert Panoc.model_parameters and AlpaqaPlugin.model_parameters and not Ipopt.model_parameters


def test_sqp_options_and_user_options_merge():
    F = rk4_function(drag_dynamics(), 0.1)
    nlp = multiple_shooting(OcpSpec(F, 3, np.eye(6), np.eye(3), np.eye(6), -np.ones(3), np.ones(3)))
    sqp = SqpHpipm(SolverSettings(max_iter=9)).options(nlp)
    rti = RtiSqpmethod(SolverSettings(max_iter=9)).options(nlp)
    assert sqp["max_iter"] == 9 and "min_iter" not in sqp and sqp["qpsol_options"]["hpipm"]["iter_max"] == 100
    assert rti["max_iter"] == rti["min_iter"] == 1 and rti["qpsol_options"]["hpipm"]["iter_max"] == 20
    assert sqp["tol_pr"] == sqp["tol_du"] == 1e-4
    merged = merge_options(sqp, {"qpsol_options": {"hpipm": {"iter_max": 7}}, "tol_pr": 1e-8})
    assert merged["qpsol_options"]["hpipm"] == {"iter_max": 7, "mode": "speed"}
    assert merged["qpsol_options"]["error_on_fail"] is False and merged["tol_pr"] == 1e-8
    assert sqp["qpsol_options"]["hpipm"]["iter_max"] == 100          # the base is not modified
