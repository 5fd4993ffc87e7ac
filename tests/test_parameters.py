"""The parameter tree: defaults as in SPEC section 2, TOML overrides, validation messages."""

import pytest

from fem_data.errors import ParameterError
from fem_data.parameters import default_robot, load_robot


def test_defaults_match_spec():
    r = default_robot()
    assert r.long_link.length == 0.70 and r.short_link.length == 0.30
    assert r.joint_c.position_on_long == 0.35
    assert r.long_link.section.I_bending == pytest.approx(0.040 * 1.5e-3**3 / 12, rel=1e-12)
    assert r.reduction.elastic_dof == 9
    assert r.slider1.force_limit == 150.0 and r.sample_time == 1e-3


def test_toml_override(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[long_link]\nlength = 0.8\n[long_link.section]\nthickness = 2e-3\n[end_effector]\nmass = 1\n")
    r = load_robot(f)
    assert r.long_link.length == 0.8 and r.long_link.section.thickness == 2e-3
    assert r.end_effector.mass == 1.0 and isinstance(r.end_effector.mass, float)
    assert r.short_link.length == 0.30


@pytest.mark.parametrize(
    "overrides, name",
    [
        ({"long_link": {"length": -0.7}}, "long_link.length"),
        ({"long_link": {"section": {"thickness": 0.0}}}, "long_link.section.thickness"),
        ({"tool": {"stiffness": -1.0}}, "tool.stiffness"),
        ({"joint_c": {"position_on_long": 0.9}}, "joint_c.position_on_long"),
        ({"short_link": {"length": 2.0}}, "short_link.length"),
        ({"long_link": {"colour": 1}}, "long_link.colour"),
        ({"sample_time": 0.0}, "sample_time"),
    ],
)
def test_bad_values_name_the_parameter(overrides, name):
    with pytest.raises(ParameterError) as err:
        load_robot(overrides=overrides)
    assert err.value.name == name
    assert name in str(err.value)


def test_parameters_are_hashable_and_frozen():
    r = default_robot()
    assert hash(r) == hash(default_robot())
    with pytest.raises(AttributeError):
        r.sample_time = 2e-3  # type: ignore[misc]


def test_shipped_default_robot_file_is_the_default():
    from pathlib import Path

    import fem_data

    path = Path(fem_data.__file__).parent / "default_robot.toml"
    assert load_robot(path) == default_robot()
    # and it spells out every parameter (a file missing one would still load)
    import tomllib

    from fem_data.parameters import robot_to_dict

    def keys(d, prefix=""):
        return {prefix + k for k, v in d.items() if not isinstance(v, dict)} | {
            x for k, v in d.items() if isinstance(v, dict) for x in keys(v, prefix + k + ".")}

    with path.open("rb") as fh:
        assert keys(tomllib.load(fh)) == keys(robot_to_dict(default_robot()))
