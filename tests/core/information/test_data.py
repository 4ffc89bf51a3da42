"""The data model: the output-error model's parameter layout and the checks of its data."""

import numpy as np
import pytest

from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import information
from tests.core.information.fixtures import maneuver_data


def test_model_layout_and_bad_input():
    model = OutputErrorModel(
        estimate_com=True,
        estimate_torque=True,
        estimate_initial_rate=True,
        estimate_bias=True,
        known=("I23",),
    )
    assert model.n_params == 18 and model.n_dynamic == 15 and len(model.free) == 17
    assert model.names[model.index("bias")][0] == "b_x"
    with pytest.raises(ValueError, match="known parameter 'Rx'"):
        OutputErrorModel(known=("Rx",))
    with pytest.raises(ValueError, match="the model has no torque"):
        OutputErrorModel().index("torque")
    data = maneuver_data("triple")
    with pytest.raises(ValueError, match="moment_origin must have shape"):
        GyroData(data.measured, data.moment_origin[:, :-1], data.force, data.com, data.dt, 0.0)
    with pytest.raises(ValueError, match="measured contains NaN"):
        GyroData(data.measured * np.nan, data.moment_origin, data.force, data.com, data.dt, 0.0)
    short = GyroData(
        data.measured[:, :2], data.moment_origin[:, :1], data.force[:, :1], data.com, data.dt, 0.0
    )
    with pytest.raises(ValueError, match="6 rates\\) cannot determine 9 parameters"):
        information(OutputErrorModel(estimate_com=True), short, np.zeros((1, 9)))
    with pytest.raises(ValueError, match="theta must have shape"):
        information(OutputErrorModel(), data, np.zeros((1, 9)))
    with pytest.raises(ValueError, match="no jet force acts in them"):  # couples only
        information(OutputErrorModel(estimate_com=True), data, np.zeros((1, 9)))
