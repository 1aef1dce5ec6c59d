"""Error messages stay short and on one line, whatever the value they show."""
from __future__ import annotations

import numpy as np

from ompl_lqr.errors import InputError, RobotFileError, ModelError, SceneError, in_file, one_line, short


def test_short_is_bounded_for_shared_structures():
    """A billion-laughs structure (9^9 leaves through shared lists) is shown, cut, without expanding it."""
    level = ["lol"] * 9
    for _ in range(8):
        level = [level] * 9
    text = short(level)
    assert len(text) <= 120 and text.startswith("[[[")


def test_short_cuts_long_values_and_keeps_one_line():
    assert len(short("x" * 10_000)) <= 120
    assert len(short(list(range(10_000)))) <= 120
    assert "\n" not in short(np.zeros((50, 50))) and len(short(np.zeros((50, 50)))) <= 120
    assert short({"a": [1, 2]}) == "{'a': [1, 2]}"
    assert short(0.25) == "0.25"

    class Broken:
        def __repr__(self):
            raise RuntimeError("no")

    assert short(Broken()).startswith("<Broken")


def test_input_error_message_names_field_and_value():
    err = InputError("limits.force", "abc", "must be a number")
    assert str(err) == "limits.force: must be a number (got 'abc')"
    assert (err.field, err.value, err.reason) == ("limits.force", "abc", "must be a number")


def test_in_file_adds_the_source_once():
    err = in_file(SceneError("start.position", [0, 0, 0], "inside keep-out 'printer'"), "scene.yaml")
    assert isinstance(err, SceneError) and str(err).endswith("(in scene.yaml) (got [0, 0, 0])")
    assert in_file(err, "scene.yaml") is err


def test_robot_file_errors_are_input_and_model_errors():
    err = RobotFileError("r.yaml: collision_radius", -3, "must be >= 0")
    assert isinstance(err, InputError) and isinstance(err, ModelError)


def test_one_line_collapses_newlines():
    assert one_line(ValueError("a\n  b\tc")) == "a b c"
    assert one_line(ValueError()) == "ValueError"
