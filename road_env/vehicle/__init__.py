"""Vehicle physics: parameter sets, second-order models, state-space forms and exact discretisation; the
nonlinear car (measured dampers, progressive springs, end stops, tire lift-off) on the same linear core."""

from road_env.vehicle.models import (
    MODEL_NAMES,
    SecondOrderModel,
    build_model,
    full_car,
    half_car,
    quarter_car,
)
from road_env.vehicle.nonlinear_model import (
    NONLINEAR,
    NonlinearModel,
    as_nonlinear,
    build_nonlinear_model,
)
from road_env.vehicle.nonlinear_params import (
    DamperCurve,
    EndStop,
    NonlinearFullCarParams,
    NonlinearHalfCarParams,
    NonlinearQuarterCarParams,
)
from road_env.vehicle.params import (
    FULL_CORNERS,
    HALF_CORNERS,
    FullCarParams,
    HalfCarParams,
    QuarterCarParams,
)
from road_env.vehicle.statespace import (
    DEFAULT_SENSORS,
    DiscreteStateSpace,
    StateSpace,
    available_channels,
    channel_unit,
    discretize,
    sensor_channels,
    state_space,
    with_actuator_lag,
)

__all__ = [
    "DEFAULT_SENSORS",
    "FULL_CORNERS",
    "HALF_CORNERS",
    "MODEL_NAMES",
    "NONLINEAR",
    "DamperCurve",
    "DiscreteStateSpace",
    "EndStop",
    "FullCarParams",
    "HalfCarParams",
    "NonlinearFullCarParams",
    "NonlinearHalfCarParams",
    "NonlinearModel",
    "NonlinearQuarterCarParams",
    "QuarterCarParams",
    "SecondOrderModel",
    "StateSpace",
    "as_nonlinear",
    "available_channels",
    "build_model",
    "build_nonlinear_model",
    "channel_unit",
    "discretize",
    "full_car",
    "half_car",
    "quarter_car",
    "sensor_channels",
    "state_space",
    "with_actuator_lag",
]
