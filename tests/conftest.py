import os

# Many tiny eigenvalue/expm calls: multi-threaded BLAS only adds contention on 2 cores.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest

from uvms.model import paper_uvms


@pytest.fixture(scope="session")
def plant():
    return paper_uvms()


@pytest.fixture(scope="session")
def bare():
    return paper_uvms(hydrodynamics=False)
