# The qmp package under test is the build tree's (ctest sets PYTHONPATH to build/<preset>/python);
# QMP_BINARY is the qmp CLI of the same build, to compare against.
import os

import pytest


@pytest.fixture(scope="session")
def qmp_binary():
    path = os.environ.get("QMP_BINARY")
    if not path or not os.path.exists(path):
        pytest.fail("QMP_BINARY must name the built qmp binary (ctest sets it)")
    return path
