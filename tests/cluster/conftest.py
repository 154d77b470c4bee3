"""One local Ray for every Ray test (a start costs seconds on two cores).

Ray is the ``cluster`` extra, which the README's test command installs: without it these tests fail,
loudly. Set ``VLINBT_SKIP_RAY=1`` to skip them on a machine without the extra on purpose."""

import os

import pytest


@pytest.fixture(scope="session")
def ray_session():
    if os.environ.get("VLINBT_SKIP_RAY") == "1":
        pytest.skip("VLINBT_SKIP_RAY=1: the Ray tests are skipped on purpose")
    from vlinbt.cluster.session import LOCAL, connect, disconnect

    ray, _ = connect(LOCAL, num_cpus=2)  # raises RayMissing, naming the install line, without the extra
    # the tests' own run functions and collectors travel by value: Ray's workers cannot import tests/
    import cluster_probes

    ray.cloudpickle.register_pickle_by_value(cluster_probes)
    yield ray
    disconnect()
