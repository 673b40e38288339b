import os

import pytest

os.environ.setdefault("JSBSIM_DEBUG", "0")
os.environ.setdefault("MPLBACKEND", "Agg")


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
