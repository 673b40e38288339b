import os

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("JSBSIM_DEBUG", "0")
os.environ.setdefault("MPLBACKEND", "Agg")

# Property tests are derandomised (the same examples on every run, so CI is reproducible) and judged
# on their assertions, not on how fast a shared machine generates examples.
settings.register_profile(
    "uav_jsbsim", derandomize=True, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)  # fmt: skip
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "uav_jsbsim"))


@pytest.fixture(scope="session")
def params():
    from uav_jsbsim.model.params import load_params

    return load_params("aerosonde")


@pytest.fixture(scope="session")
def jsb():
    from uav_jsbsim.backends.jsbsim_backend import EarthOptions, JSBSimBackend

    return JSBSimBackend(1, earth=EarthOptions(h_ref_m=1000.0))


@pytest.fixture(scope="session")
def twin():
    from uav_jsbsim.backends.twin_backend import TwinBackend
    from uav_jsbsim.model.twin import Environment

    return TwinBackend(1, env=Environment(h_ref_m=1000.0))
