"""The base install does not need Ray: without the cluster extra, --ray exits 2 with the install line."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# ray hidden from the interpreter as if the extra were not installed (sys.modules[name] = None makes
# `import ray` raise ImportError)
HIDE_RAY = "import sys, runpy; sys.modules['ray'] = None; sys.argv = sys.argv[1:]; runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)"


def _run_without_ray(*argv: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-c", HIDE_RAY, *argv], capture_output=True, text=True, timeout=300, env=env
    )


@pytest.mark.parametrize(
    "argv",
    [
        (
            "vlinbt.bench",
            "tables",
            "--runs",
            "1",
            "--scenarios",
            "dynamic_pick_place",
            "--methods",
            "vlinbt",
            "--ray",
        ),
        ("vlinbt.bench", "faults", "--runs", "1", "--motion", "ik", "--ray", "auto"),
        ("vlinbt.policy.evaluate", "--tasks", "2", "--baseline", "goal", "--ray"),
    ],
    ids=["tables", "faults", "evaluate"],
)
def test_ray_without_the_cluster_extra_exits_2_with_the_install_line(argv):
    done = _run_without_ray(*argv)
    assert done.returncode == 2, done.stderr[-2000:]
    assert 'pip install "vlinbt[cluster]"' in done.stderr
    assert "Traceback" not in done.stderr


def test_the_bench_runs_without_ray_when_not_asked_for_it():
    done = _run_without_ray("vlinbt.bench", "tables", "--help")
    assert done.returncode == 0 and "--ray" in done.stdout


def test_ray_client_without_grpcio_names_what_to_install(monkeypatch):
    import vlinbt.cluster.session as session
    from vlinbt.cluster.session import RayMissing

    monkeypatch.setitem(sys.modules, "grpc", None)  # the cluster extra is plain ray, without grpcio
    with pytest.raises(RayMissing, match=r"ray\[client\]"):
        session.connect("ray://head:10001")
