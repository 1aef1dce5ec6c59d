"""The flag converters accept the valid range and refuse the rest with the value in the message."""
from __future__ import annotations

import argparse

import pytest

from ompl_lqr.commands import argtypes


@pytest.mark.parametrize("text,value", [("0", 0), ("1", 1), (str(2**32 - 1), 2**32 - 1)])
def test_seed_range(text, value):
    assert argtypes.seed(text) == value


@pytest.mark.parametrize("text", ["-1", str(2**32), str(2**70), "1.5", "abc", ""])
def test_bad_seeds(text):
    with pytest.raises(argparse.ArgumentTypeError, match=repr(text).replace("*", r"\*")):
        argtypes.seed(text)


@pytest.mark.parametrize("convert,good,bad", [
    (argtypes.positive, ["1e-9", "0.1", "5"], ["0", "-1", "nan", "inf", "-inf", "1e400", "abc"]),
    (argtypes.nonnegative, ["0", "0.5"], ["-1e-9", "nan", "inf", "x"]),
    (argtypes.positive_int, ["1", "20"], ["0", "-3", "2.5", "abc"]),
])
def test_number_converters(convert, good, bad):
    for text in good:
        assert convert(text) == float(text)
    for text in bad:
        with pytest.raises(argparse.ArgumentTypeError):
            convert(text)
