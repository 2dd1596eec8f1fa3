import pytest

from cubli_mj.robots import get_robot


@pytest.fixture(scope="session")
def cubli():
    return get_robot("cubli")


@pytest.fixture(scope="session")
def cubli_params(cubli):
    return cubli.load_params()
