"""The validation helpers every config uses (``marl_sampling/_validation.py``): each test names
the failure, found by the config fuzzing and the soak, that it guards against."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from marl_sampling._validation import (
    MAX_MAGNITUDE,
    MAX_SUBSTEPS,
    as_array,
    check_magnitudes,
    finite_scalar,
    flag,
    substeps,
)


def test_a_string_is_not_a_number():
    """``float("1.0")`` used to let ``diffusivity="1.0"`` through as a string-valued config."""
    with pytest.raises(ValueError, match="dt must be a real number"):
        finite_scalar("1.0", "dt")
    assert finite_scalar(np.float32(2.5), "dt") == 2.5
    assert finite_scalar(3, "dt") == 3.0


def test_as_array_names_the_field_for_non_numbers():
    """numpy's own messages ("could not convert string to float", a TypeError for a dict,
    "inhomogeneous shape") did not name the field."""
    for bad in ({"a": 1}, ("a", "b"), ((1.0, 2.0), (3.0,))):
        with pytest.raises(ValueError, match="home must be an array of real numbers"):
            as_array(bad, "home", (3,))


@dataclass(frozen=True)
class _Cfg:
    speed: float = 1.0
    span: tuple = (1.0, 2.0)
    name: str = "x"
    on: bool = True


def test_check_magnitudes():
    check_magnitudes(_Cfg())
    check_magnitudes(_Cfg(speed=float("nan"), name=None))  # left to the config's own checks
    with pytest.raises(ValueError, match="speed must be at most"):
        check_magnitudes(_Cfg(speed=1e308))
    with pytest.raises(ValueError, match="speed must be at most"):
        check_magnitudes(_Cfg(speed=-math.inf))
    with pytest.raises(ValueError, match="span must be at most"):
        check_magnitudes(_Cfg(span=(1.0, 2 * MAX_MAGNITUDE)))
    with pytest.raises(ValueError, match="speed must be at least"):
        check_magnitudes(_Cfg(speed=1e-300), scales=("speed",))
    check_magnitudes(_Cfg(speed=1e-300))  # not a scale: fine


def test_flag_and_substeps():
    assert flag(np.bool_(True), "on") is True
    for bad in ("yes", "False", 1, None):
        with pytest.raises(ValueError, match="on must be True or False"):
            flag(bad, "on")
    assert substeps(0.02, 0.005, "dt") == 4
    assert substeps(0.001, 0.005, "dt") == 1
    with pytest.raises(ValueError, match="dt: .* more than"):
        substeps(MAX_SUBSTEPS * 0.005 * 1.01, 0.005, "dt")
