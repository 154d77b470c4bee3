"""Fast Downward's translator in the warm server: the same SAS task and the same plans as a translator
process of its own, no state carried from one call to the next, and the limits, timeouts and fallbacks
of a process of its own."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlinbt.scenario import load_scenario
from vlinbt.vlin.downward import FastDownward, _WarmServer
from vlinbt.vlin.loop import load_domain, plan_instruction
from vlinbt.vlin.rule_based import RuleInterpreter

SCENARIOS = (
    "find_mouse",
    "dynamic_pick_place",
    "stow_remote",
    "tidy_drawers",
    "two_goals",
    "two_in_one_drawer",
)


@pytest.fixture(scope="module")
def problems() -> dict[str, tuple[str, str]]:
    """Each office scenario's (domain, problem) as the rule interpreter writes it."""
    out = {}
    for name in SCENARIOS:
        sc = load_scenario(name, seed=0)
        res = plan_instruction(sc.instruction, sc.initial_scene(), sc.domain_path, RuleInterpreter())
        assert res.ok, (name, res.message)
        out[name] = (load_domain(sc.domain_path), res.problem)
    return out


def _folder(tmp_path: Path, name: str, domain: str, problem: str) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "domain.pddl").write_text(domain)
    (d / "problem.pddl").write_text(problem)
    return d


def _translate_in_a_process(fd: FastDownward, d: Path) -> int:
    env = dict(os.environ, PYTHONPATH=str(fd.translate_dir))
    cmd = [sys.executable, "-m", "fast_downward.translate", "domain.pddl", "problem.pddl"]
    return subprocess.run(cmd, cwd=d, env=env, capture_output=True, check=False).returncode


def test_the_warm_server_writes_the_sas_task_a_translator_process_writes(tmp_path, problems):
    fd = FastDownward()
    server = _WarmServer.of(fd.translate_dir, fd.search_bin)
    limits = (10, 2048 << 20, 64 << 20)
    # every problem twice, each after another one: a translation sees nothing of the one before
    order = [*SCENARIOS, *reversed(SCENARIOS)]
    for i, name in enumerate(order):
        domain, problem = problems[name]
        warm = _folder(tmp_path, f"warm{i}", domain, problem)
        cold = _folder(tmp_path, f"cold{i}", domain, problem)
        assert server.translate(warm, time.perf_counter() + 30, limits) == 0
        assert _translate_in_a_process(fd, cold) == 0
        assert (warm / "output.sas").read_bytes() == (cold / "output.sas").read_bytes(), name
        assert "Done!" in (warm / "translate.log").read_text()


def test_warm_and_process_translators_give_the_same_plans_on_the_office_problems(problems):
    warm, process = FastDownward(translator="warm"), FastDownward(translator="process")
    for name, (domain, problem) in problems.items():
        a, b = warm.solve(domain, problem), process.solve(domain, problem)
        assert a.status == b.status == "plan", (name, a.message, b.message)
        assert a.plan == b.plan and len(a.plan) >= 2, name


def test_a_problem_the_translator_refuses_fails_alike_in_both(problems):
    domain, problem = problems["find_mouse"]
    bad = problem.replace("(:init", "(:init (no-such-predicate desk)", 1)
    warm, process = FastDownward(translator="warm"), FastDownward(translator="process")
    a, b = warm.solve(domain, bad), process.solve(domain, bad)
    assert a.status == b.status == "error" and a.exit_code == b.exit_code != 0
    assert "no-such-predicate" in a.message and a.message == b.message


def test_a_translation_past_the_deadline_is_killed_and_the_server_goes_on(tmp_path, problems):
    domain, problem = problems["find_mouse"]
    fd = FastDownward()
    server = _WarmServer.of(fd.translate_dir, fd.search_bin)
    d = _folder(tmp_path, "slow", domain, problem)
    t = time.perf_counter()
    assert server.translate(d, time.perf_counter() + 0.001, (10, 2048 << 20, 64 << 20)) is None
    assert time.perf_counter() - t < 5.0
    assert _WarmServer.of(fd.translate_dir, fd.search_bin) is server and server.proc.poll() is None
    res = fd.solve(domain, problem)
    assert res.status == "plan" and res.translate_ms > 0
    assert FastDownward(time_limit_s=0.02).solve(domain, problem).status == "timeout"


def test_the_translation_runs_under_the_limits_and_without_the_api_key(tmp_path, problems, monkeypatch):
    domain, problem = problems["find_mouse"]
    monkeypatch.setenv("VLINBT_LLM_API_KEY", "sk-test-secret-5")
    for server in list(_WarmServer._servers.values()):
        server.close()  # a server started now sees the key in this process's environment
    fd = FastDownward()
    server = _WarmServer.of(fd.translate_dir, fd.search_bin)
    with open(f"/proc/{server.proc.pid}/environ", "rb") as fh:
        env = fh.read().split(b"\0")
    assert not any(e.startswith(b"VLINBT_LLM") for e in env)
    # no room for the SAS file: refused, not written past the limit
    d = _folder(tmp_path, "small", domain, problem)
    rc = server.translate(d, time.perf_counter() + 30, (10, 2048 << 20, 200))
    assert rc != 0 and (not (d / "output.sas").exists() or (d / "output.sas").stat().st_size <= 200)
    assert FastDownward(memory_limit_mb=10).solve(domain, problem).status in ("memory", "error")


def test_a_dead_server_is_replaced_by_a_fresh_one_at_the_next_call(problems):
    domain, problem = problems["find_mouse"]
    fd = FastDownward()
    server = _WarmServer.of(fd.translate_dir, fd.search_bin)
    assert fd.solve(domain, problem).status == "plan"
    os.kill(server.proc.pid, signal.SIGKILL)
    server.proc.wait()
    res = fd.solve(domain, problem)
    assert res.status == "plan"
    fresh = _WarmServer.of(fd.translate_dir, fd.search_bin)
    assert fresh is not server and fresh.proc.poll() is None
    assert fd.solve(domain, problem).status == "plan"


def test_the_search_runs_from_the_server_not_from_this_process(problems, monkeypatch):
    domain, problem = problems["find_mouse"]
    from vlinbt.vlin import downward

    spawned = []
    real_run = subprocess.run
    monkeypatch.setattr(downward.subprocess, "run", lambda *a, **kw: spawned.append(a) or real_run(*a, **kw))
    res = FastDownward().solve(domain, problem)
    assert res.status == "plan" and res.search_ms > 0 and spawned == []  # no fork of this process
    res = FastDownward(translator="process").solve(domain, problem)
    assert res.status == "plan" and len(spawned) == 2  # translator, then search
