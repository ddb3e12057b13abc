"""The parameter set: typed values, range checks, stable indices."""

from __future__ import annotations

import math

import pytest

from sitl.mav_enums import MavParamType
from sitl.params import PARAM_ID_MAX_LEN, PARAMETERS, ParamSet, ParamValueError, UnknownParam

REQUIRED = (
    "MIS_TAKEOFF_ALT",
    "MPC_XY_CRUISE",
    "MPC_XY_VEL_MAX",
    "MPC_Z_VEL_MAX_UP",
    "MPC_Z_VEL_MAX_DN",
    "MPC_TKO_SPEED",  # the companion raises it to climb faster than PX4's 1.5 m/s
    "MPC_LAND_SPEED",
    "RTL_RETURN_ALT",
    "NAV_ACC_RAD",
    "COM_OF_LOSS_T",
    "COM_OBL_RC_ACT",
    "COM_LOW_BAT_ACT",
    "BAT_LOW_THR",
    "BAT_CRIT_THR",
    "BAT1_CAPACITY",
    "GF_ACTION",
    "SIM_RANGE_M",
    "SIM_RANGE_HZ",
    "SIM_RANGE_NOISE",
)


def test_the_required_parameters_exist_with_defaults_inside_their_ranges():
    params = ParamSet()
    for name in REQUIRED:
        assert name in params
    for spec in PARAMETERS:
        assert len(spec.name) <= PARAM_ID_MAX_LEN
        assert spec.min <= spec.default <= spec.max, spec.name
        assert params.get(spec.name) == spec.default
        if spec.type is MavParamType.INT32:
            assert spec.default == int(spec.default)


def test_get_and_set_by_name_and_by_index_agree():
    params = ParamSet()
    index = params.index_of("MPC_XY_CRUISE")
    assert params.spec(index).name == "MPC_XY_CRUISE"
    params.set(index, 8.5)
    assert params.get("MPC_XY_CRUISE") == 8.5
    assert params.items()[index] == ("MPC_XY_CRUISE", 8.5)


def test_index_order_is_the_declaration_order():
    assert ParamSet().names() == tuple(spec.name for spec in PARAMETERS)
    assert ParamSet().names()[0] == "MIS_TAKEOFF_ALT"


@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0, 1000.0])
def test_out_of_range_and_nan_are_rejected_and_the_old_value_kept(value):
    params = ParamSet()
    with pytest.raises(ParamValueError) as error:
        params.set("MPC_XY_CRUISE", value)
    assert error.value.name == "MPC_XY_CRUISE"
    assert params.get("MPC_XY_CRUISE") == 5.0


def test_int_parameters_refuse_fractions_and_values_outside_their_enum():
    params = ParamSet()
    with pytest.raises(ParamValueError, match="not an integer"):
        params.set("GF_ACTION", 2.5)
    with pytest.raises(ParamValueError, match="not one of"):
        params.set("GF_ACTION", 4)
    assert params.set("GF_ACTION", 3.0) == 3.0
    assert params.get_int("GF_ACTION") == 3


@pytest.mark.parametrize("key", ["NO_SUCH_PARAM", -1, 10_000, True])
def test_unknown_names_and_indices_raise_unknown_param(key):
    params = ParamSet()
    with pytest.raises(UnknownParam):
        params.get(key)
    with pytest.raises(UnknownParam):
        params.set(key, 1.0)


def test_overrides_are_checked_like_sets():
    assert ParamSet({"RTL_RETURN_ALT": 120.0}).get("RTL_RETURN_ALT") == 120.0
    with pytest.raises(ParamValueError):
        ParamSet({"RTL_RETURN_ALT": -5.0})


def test_version_counts_successful_sets_only():
    params = ParamSet()
    params.set("NAV_ACC_RAD", 3.0)
    with pytest.raises(ParamValueError):
        params.set("NAV_ACC_RAD", -3.0)
    assert params.version == 1
