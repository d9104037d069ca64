import pandas as pd
import pytest

from auvplan.env import Scenario
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from tests.conftest import EXAMPLES


@pytest.fixture(scope="session")
def scs_field_small(scs_ocean):
    """The default synthetic ocean's field with the Table-4 fleet."""
    _, ocean = scs_ocean
    temp = ocean.forecast.temp
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))
    return field, Scenario.from_yaml(EXAMPLES / "table4.yaml")
