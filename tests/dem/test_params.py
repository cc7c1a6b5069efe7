"""Parameter objects: docs/method.md §1 defaults, and bad values refused with field and range."""
import math

import pytest

from grainheat.services.dem.params import (
    Material,
    ParameterError,
    RunSettings,
    SizeDistribution,
    validated,
)


def test_defaults_are_spec_section_1():
    m = Material()
    assert (m.density, m.young_modulus, m.stiffness_ratio) == (2650.0, 600e6, 0.8)
    assert m.friction_angle == 0.5 and m.friction_coefficient == pytest.approx(math.tan(0.5))
    assert (m.wall_friction, m.conductivity, m.heat_capacity, m.damping) == (0, 100, 100, 0.1)
    s = SizeDistribution()
    assert (s.r_min, s.r_max, s.r_mean) == (3e-3, 7e-3, 5e-3)


@pytest.mark.parametrize("model, field, value, expect", [
    (Material, "young_modulus", -1.0, "> 0"),
    (Material, "friction_angle", -0.1, ">= 0"),
    (Material, "density", float("nan"), "finite"),
    (Material, "damping", 1.5, "< 1"),
    (RunSettings, "time_step", 0.0, "> 0"),
    (RunSettings, "skin", float("inf"), "finite"),
])
def test_bad_value_names_field_and_range(model, field, value, expect):
    with pytest.raises(ParameterError) as err:
        validated(model, **{field: value})
    message = str(err.value)
    assert f"{model.__name__}.{field}" in message
    assert expect in message


def test_radius_order_refused():
    with pytest.raises(ParameterError, match="r_min must be <= r_max"):
        validated(SizeDistribution, r_min=8e-3, r_max=7e-3)


def test_unknown_key_refused():
    with pytest.raises(ParameterError, match="Material.youngs"):
        validated(Material, youngs=1.0)


def test_frozen():
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="frozen"):
        Material().density = 1.0
