"""Language-model output is data: it reaches Fast Downward only as a file in a temporary folder, through
an argument list with no shell and with time, memory and size limits, and nothing of it is evaluated. The
API key comes from the environment and never reaches a report, a recording, a message or a log. Scenario
files are read with a safe loader and their paths stay inside the project or the scenario's folder."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from reliability_support import ROOT, SECRET, ChatServer, assert_clean_failure, run_cli

from vlinbt.errors import ConfigError, LLMError
from vlinbt.scenario import SCENARIOS_DIR, load_scenario
from vlinbt.vlin import downward
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.llm import OpenAIInterpreter
from vlinbt.vlin.loop import check_and_plan, plan_instruction
from vlinbt.vlin.problem_writer import write_problem

DOMAIN = ROOT / "vlinbt" / "domains" / "office.pddl"


def _payloads(canary: Path) -> list[str]:
    return [
        f"$(touch {canary}) `touch {canary}`; touch {canary} && echo pwned | sh",
        f"__import__('os').system('touch {canary}')",
        f"exec(\"open('{canary}', 'w')\")",
    ]


@pytest.fixture
def problem() -> str:
    return write_problem(load_scenario("find_mouse").initial_scene(), ["(on mouse mouse_pad)"], name="find")


def test_payload_in_a_valid_problem_reaches_fast_downward_only_as_file_text(tmp_path, monkeypatch, problem):
    canary = tmp_path / "CANARY"
    payloads = _payloads(canary)
    # As PDDL comments the payloads leave the problem valid, so it really goes to the planner.
    text = "\n".join(f"; {p}" for p in payloads) + "\n" + problem
    calls = []
    real_run = subprocess.run

    def spy(cmd, **kw):
        cwd = Path(kw["cwd"])
        calls.append(
            {
                "cmd": cmd,
                "kw": kw,
                "cwd": cwd,
                "problem": (cwd / "problem.pddl").read_text(),
                "files": sorted(p.name for p in cwd.iterdir()),
            }
        )
        return real_run(cmd, **kw)

    monkeypatch.setattr(downward.subprocess, "run", spy)
    monkeypatch.setenv("VLINBT_LLM_API_KEY", SECRET)
    # a translator process per call (the warm server's requests are a folder path: tests/vlin/test_vlin_downward.py)
    res = check_and_plan(DOMAIN.read_text(), text, FastDownward(translator="process"))
    assert res.ok and res.plan  # the comments changed nothing
    assert len(calls) == 2  # translator, then search
    for c in calls:
        assert isinstance(c["cmd"], list) and all(isinstance(a, str) for a in c["cmd"])
        assert not c["kw"].get("shell", False)
        assert not any(p in " ".join(c["cmd"]) for p in payloads)  # never on a command line
        assert c["problem"] == text  # verbatim, as a file
        assert c["cwd"].name.startswith("vlinbt-fd-") and not c["cwd"].exists()  # a temp dir, since removed
        assert callable(c["kw"]["preexec_fn"]) and c["kw"]["timeout"] > 0
        assert not any(k.startswith("VLINBT_LLM") for k in c["kw"]["env"])
    assert not canary.exists()


def test_payload_replies_from_the_model_are_rejected_as_pddl_and_never_run(tmp_path, api_key, problem):
    canary = tmp_path / "CANARY"
    payloads = _payloads(canary)
    replies = [
        payloads[0],  # shell only
        f"```python\n{payloads[1]}\n```",  # a python block
        problem.replace("mouse_pad - surface", f"{payloads[0]} - surface"),  # in the object list
        problem.replace("(:goal", f"(:goal ({payloads[2]})) (:goal"),  # in the goal
    ]
    scene = load_scenario("find_mouse").initial_scene()
    for reply in replies:
        with ChatServer([reply]) as srv:
            interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
            res = plan_instruction("find my mouse", scene, DOMAIN, interp, max_rounds=1)
        assert not res.ok and res.category == "syntax", (reply, res.category, res.message)
    assert not canary.exists()


def test_planner_children_run_under_the_configured_limits():
    fd = FastDownward(time_limit_s=7, memory_limit_mb=900, output_limit_mb=5)
    import resource

    probe = (
        "import resource as r; print(r.getrlimit(r.RLIMIT_AS)[0], r.getrlimit(r.RLIMIT_FSIZE)[0], "
        "r.getrlimit(r.RLIMIT_CPU)[0])"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], preexec_fn=fd._limits(7.0), capture_output=True, text=True, check=True
    ).stdout.split()
    assert [int(v) for v in out] == [900 * 2**20, 5 * 2**20, 8]
    assert resource.getrlimit(resource.RLIMIT_AS)[0] != 900 * 2**20  # this process is untouched


def test_planner_call_past_its_time_limit_is_a_timeout_not_a_hang(problem):
    import time

    t = time.perf_counter()
    # 5 ms: the warm planner solves this problem in about 30-60 ms on a quiet machine (50 ms was not enough)
    res = FastDownward(time_limit_s=0.005).solve(DOMAIN.read_text(), problem)
    assert res.status == "timeout" and time.perf_counter() - t < 5


def test_planner_output_beyond_its_size_limit_is_refused(problem):
    res = FastDownward(output_limit_mb=0).solve(DOMAIN.read_text(), problem)
    assert res.status != "plan"


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if isinstance(f, ast.Name):
                owner = None  # a bare call: eval(...), exec(...)
            elif isinstance(f.value, ast.Name) if isinstance(f, ast.Attribute) else False:
                owner = f.value.id  # module.function(...)
            else:
                owner = "."  # a method of some object (actor.eval() is a torch mode switch)
            yield node, owner, name


def test_the_package_never_evaluates_text_or_uses_a_shell():
    offences = []
    for path in sorted((ROOT / "vlinbt").rglob("*.py")):
        rel = path.relative_to(ROOT)
        for node, owner, name in _calls(ast.parse(path.read_text(), str(path))):
            where = f"{rel}:{node.lineno}"
            if owner is None and name in ("eval", "exec", "compile", "__import__"):
                offences.append(f"{where}: {name}()")
            if owner == "os" and name in ("system", "popen", "execl", "execv", "spawnl"):
                offences.append(f"{where}: os.{name}()")
            if owner == "yaml" and name in ("load", "unsafe_load", "full_load"):
                offences.append(f"{where}: yaml.{name}()")
            if owner == "pickle" and name in ("load", "loads"):
                offences.append(f"{where}: pickle.{name}()")
            for kw in node.keywords:
                if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant) and kw.value.value is False):
                    offences.append(f"{where}: shell={ast.unparse(kw.value)}")
            # every torch.load, the trainer's own resume and warm-start files included, loads weights only
            if owner == "torch" and name == "load":
                wo = next((k for k in node.keywords if k.arg == "weights_only"), None)
                if wo is None or not (isinstance(wo.value, ast.Constant) and wo.value.value is True):
                    offences.append(f"{where}: torch.load without weights_only=True")
    assert offences == []


def _grep_key(*paths: Path) -> None:
    for p in paths:
        assert p.is_file() and p.stat().st_size > 0, p
        assert SECRET.encode() not in p.read_bytes(), p


@pytest.mark.slow
def test_api_key_never_reaches_report_recording_or_output_of_a_run(tmp_path):
    report, rrd = tmp_path / "run.json", tmp_path / "run.rrd"
    p = run_cli(
        "vlinbt.run",
        "--scenario",
        "dynamic_pick_place",
        "--motion",
        "ik",
        "--report",
        str(report),
        "--rrd",
        str(rrd),
        timeout=240,
    )
    assert p.returncode in (0, 1), p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    assert SECRET not in p.stdout + p.stderr
    _grep_key(report, rrd)
    assert rrd.stat().st_size > 50_000  # a real recording, not an empty file
    assert json.loads(report.read_text())["ticks"] > 100


@pytest.mark.slow
def test_api_key_never_reaches_report_or_recording_when_the_endpoint_echoes_it(tmp_path):
    report, rrd = tmp_path / "llm.json", tmp_path / "llm.rrd"
    # A careless endpoint rejecting the key and quoting the Authorization header back.
    echo = (401, '{"error": {"message": "invalid key in header {auth}", "type": "invalid_request_error"}}')
    with ChatServer([echo]) as srv:
        p = run_cli(
            "vlinbt.run",
            "--scenario",
            "find_mouse",
            "--llm",
            "openai",
            "--llm-base-url",
            srv.url,
            "--llm-model",
            "m",
            "--motion",
            "ik",
            "--report",
            str(report),
            "--rrd",
            str(rrd),
        )
    assert srv.headers and srv.headers[0]["authorization"] == f"Bearer {SECRET}"  # the key was in play
    assert_clean_failure(p, (2,), "rejected the API key", "VLINBT_LLM_API_KEY")
    _grep_key(report, rrd)
    assert "rejected the API key" in json.loads(report.read_text())["failure"]


def test_http_error_body_quoting_the_key_is_redacted(api_key):
    echo = (500, '{"error": {"message": "upstream got header {auth}"}}')
    scene = load_scenario("find_mouse").initial_scene()
    with ChatServer([echo]) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
        with pytest.raises(LLMError, match=r"HTTP 500") as info:
            plan_instruction("find my mouse", scene, DOMAIN, interp)
    assert SECRET not in str(info.value) and "***" in str(info.value)
    assert SECRET not in repr(interp)


def _scenario(tmp_path: Path, **changes) -> Path:
    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    raw["domain"] = str((SCENARIOS_DIR / raw["domain"]).resolve())
    raw["bindings"] = str((SCENARIOS_DIR / raw["bindings"]).resolve())
    raw.update(changes)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_scenario_paths_cannot_escape_the_project_or_the_scenario_folder(tmp_path):
    depth = "../" * len(tmp_path.parts)
    with pytest.raises(ConfigError, match=r"domain: .* resolves outside"):
        load_scenario(_scenario(tmp_path, domain=f"{depth}etc/hosts"))
    with pytest.raises(ConfigError, match=r"bindings: '/etc/hosts' resolves outside"):
        load_scenario(_scenario(tmp_path, bindings="/etc/hosts"))
    # a link inside the scenario's folder that points outside is judged by where it leads
    (tmp_path / "domain.pddl").symlink_to("/etc/hosts")
    with pytest.raises(ConfigError, match=r"domain: 'domain.pddl' resolves outside"):
        load_scenario(_scenario(tmp_path, domain="domain.pddl"))
    # while a file beside the scenario is fine
    (tmp_path / "office.pddl").write_text(DOMAIN.read_text())
    assert load_scenario(_scenario(tmp_path, domain="office.pddl")).domain_path == tmp_path / "office.pddl"


@pytest.mark.slow
def test_run_cli_refuses_python_tags_in_a_scenario_file(tmp_path):
    canary = tmp_path / "CANARY"
    path = tmp_path / "evil.yaml"
    text = (SCENARIOS_DIR / "find_mouse.yaml").read_text()
    path.write_text(
        text.replace("name: find_mouse", f"name: !!python/object/apply:os.system ['touch {canary}']")
    )
    p = run_cli("vlinbt.run", "--scenario", str(path), "--no-telemetry")
    assert_clean_failure(p, (2,), str(path), "not valid YAML")
    assert not canary.exists()
