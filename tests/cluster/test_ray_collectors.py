"""Rollout collectors as Ray actors collect what the same collectors collect in this process."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cluster_probes import GoalLineCollector

from vlinbt.cluster.collectors import RayCollectorPool
from vlinbt.cluster.session import LOCAL

CONFIG = {"envs": 2, "arms": 2}


def _same(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(np.array_equal(a[k], b[k]) for k in a)


def test_ray_collectors_collect_what_local_collectors_collect_index_by_index(ray_session):
    here = [GoalLineCollector(CONFIG, 7, i) for i in range(2)]
    with RayCollectorPool(CONFIG, 7, 2, LOCAL, factory=GoalLineCollector) as pool:
        assert len(pool) == 2
        for state in (None, {"gain": np.array(0.5)}):
            pool.set_actor(state)
            for c in here:
                c.set_actor(state)
            batches = pool.collect(20)
            expected = [c.collect(20) for c in here]
            assert all(_same(b, e) for b, e in zip(batches, expected))
            assert [int(b["env_steps"]) for b in batches] == [40, 40]
        # the two collectors are seeded apart
        assert not np.array_equal(batches[0]["reward"], batches[1]["reward"])
        pool.submit(5)  # the learner's split form: start, update meanwhile, then gather
        assert all(_same(b, c.collect(5)) for b, c in zip(pool.gather(), here))
    assert ray_session.is_initialized()  # the pool leaves a Ray it did not start running


def test_a_collector_that_cannot_be_built_fails_the_pool_at_once(ray_session):
    with pytest.raises(Exception, match="arms"):
        RayCollectorPool({"envs": 2, "arms": 3}, 0, 1, LOCAL, factory=GoalLineCollector)


@pytest.mark.slow
def test_ray_collectors_collect_what_the_trainers_local_collectors_collect(ray_session, tmp_path):
    from dataclasses import asdict, replace

    from vlinbt.policy.collect import task_pool
    from vlinbt.policy.train import LocalCollectorPool, load_config

    cfg = replace(
        load_config("configs/policy/reach.json"),
        run_dir=str(tmp_path / "run"), dual_envs=3, single_envs=2, static_pool=12, dynamic_pool=4,
    )  # fmt: skip
    Path(cfg.run_dir).mkdir()
    task_pool(cfg)  # drawn once, as train does before it starts the collectors
    config = asdict(cfg)
    batches = {}
    for name, pool in (("local", LocalCollectorPool(config, 3, 2)), ("ray", RayCollectorPool(config, 3, 2))):
        try:
            pool.set_actor(None)
            batches[name] = pool.collect(12) + pool.collect(12)
        finally:
            pool.close()
    assert len(batches["ray"]) == len(batches["local"]) == 4
    assert all(_same(r, loc) for r, loc in zip(batches["ray"], batches["local"]))
    assert all(int(b["env_steps"]) >= 12 for b in batches["ray"])
    assert not _same(batches["ray"][0], batches["ray"][1])  # collectors 0 and 1 step different episodes
