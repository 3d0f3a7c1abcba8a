import pytest

from uvms.model import paper_uvms


@pytest.fixture(scope="session")
def plant():
    return paper_uvms()


@pytest.fixture(scope="session")
def bare():
    return paper_uvms(hydrodynamics=False)
