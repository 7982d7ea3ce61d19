"""The settings vectors of the compiled kernels: each named position holds its setting."""

import pytest

from sims.compiled import _params
from sims.world import RobotSettings, SensorSettings


@pytest.mark.parametrize(("settings", "fields", "build", "prefix"), [
    (RobotSettings(dt=0.3, v_max=1.1, omega_max=0.7, reach_radius=0.9, heading_gain=1.7,
                   a_v=0.02, b_v=0.03, a_omega=0.04, b_omega=0.05),
     _params.ROBOT_FIELDS, _params.robot_parameters, "ROBOT_"),
    (SensorSettings(max_range=6.5, half_fov=1.2, range_noise_fraction=0.15, bearing_std=0.02,
                    p_detect=0.8),
     _params.SENSOR_FIELDS, _params.sensor_parameters, "SENSOR_"),
])
def test_each_named_position_holds_the_setting_of_its_name(settings, fields, build, prefix):
    vector = build(settings)
    names = {"reach_radius": "REACH", "range_noise_fraction": "RANGE_NOISE"}
    assert vector.shape == (len(fields),)
    positions = set()
    for field in fields:
        position = getattr(_params, prefix + names.get(field, field.upper()))
        positions.add(position)
        assert vector[position] == getattr(settings, field), field
    assert positions == set(range(len(fields)))
