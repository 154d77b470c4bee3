"""Bad input gets a clear message, never a traceback: malformed scenario files, instructions that cannot be
grounded, language-model endpoints that misbehave, and broken policy checkpoints. Where the contract is an
exit code the CLI runs as a subprocess; the other cases go through the same code in-process."""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import pytest
import yaml
from reliability_support import ChatServer, assert_clean_failure, closed_port_url, run_cli

from vlinbt.errors import CheckpointError, LLMError
from vlinbt.scenario import DOMAINS_DIR, SCENARIOS_DIR, load_scenario
from vlinbt.vlin.llm import MAX_REPLY_CHARS, OpenAIInterpreter
from vlinbt.vlin.loop import plan_instruction
from vlinbt.vlin.problem_writer import write_problem

DOMAIN = DOMAINS_DIR / "office.pddl"


def _scenario_file(tmp_path: Path, mutate) -> Path:
    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    raw["domain"] = str((SCENARIOS_DIR / raw["domain"]).resolve())
    raw["bindings"] = str((SCENARIOS_DIR / raw["bindings"]).resolve())
    mutate(raw)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _unknown_class(raw):
    raw["scene"]["objects"]["mouse"]["class"] = "keyboard"


def _unreachable(raw):
    raw["scene"]["objects"]["mouse_pad"]["xy"] = [1.9, 0.0]


def _unknown_key(raw):
    raw["limits"]["max_replans_per_drawer"] = 2


def _unknown_disturbed_object(raw):
    raw["disturbances"] = [{"body": "stapler", "at_s": 1.0, "move_by": [0.1, 0.0, 0.0]}]


SCENARIO_CASES = {
    "unknown object class": (_unknown_class, "scene.objects.mouse.class: unknown object class 'keyboard'"),
    "unreachable pose": (_unreachable, "scene.objects.mouse_pad.xy:"),
    "unknown key": (_unknown_key, "limits.max_replans_per_drawer: unknown key"),
    "unknown object in a disturbance": (_unknown_disturbed_object, "disturbances[0].body: unknown object"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(SCENARIO_CASES))
def test_run_cli_rejects_a_bad_scenario_file_in_one_line_naming_file_and_key(tmp_path, case):
    mutate, key = SCENARIO_CASES[case]
    path = _scenario_file(tmp_path, mutate)
    p = run_cli("vlinbt.run", "--scenario", str(path), "--no-telemetry", "--motion", "ik")
    assert_clean_failure(p, (2,), str(path), key)
    # pybullet prints its build banner on stderr at import; the message itself is one line
    lines = [ln for ln in p.stderr.strip().splitlines() if not ln.startswith("pybullet build time")]
    assert len(lines) == 1 and lines[0].startswith("vlinbt: "), p.stderr


@pytest.mark.slow
def test_run_cli_rejects_broken_yaml_and_a_missing_file_with_exit_2(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nscene: {arms: [1, 2\n")
    p = run_cli("vlinbt.run", "--scenario", str(broken), "--no-telemetry")
    assert_clean_failure(p, (2,), str(broken), "not valid YAML", "line")
    p = run_cli("vlinbt.run", "--scenario", str(tmp_path / "nowhere.yaml"), "--no-telemetry")
    assert_clean_failure(p, (2,), "nowhere.yaml: scenario file not found")


@pytest.mark.slow
def test_a_negative_seed_is_a_usage_error():
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--seed", "-1", "--print-tree")
    assert_clean_failure(p, (2,), "seed")


@pytest.mark.slow
def test_a_folder_given_as_the_scenario_is_a_usage_error(tmp_path):
    p = run_cli("vlinbt.run", "--scenario", str(tmp_path), "--print-tree")
    assert_clean_failure(p, (2,), str(tmp_path))


@pytest.mark.slow
@pytest.mark.parametrize("flag", ["--rrd", "--report"])
def test_an_output_path_that_cannot_be_written_is_a_usage_error(flag):
    target = "/proc/no-such-folder/out" + (".rrd" if flag == "--rrd" else ".json")
    # checked before the world is built, so an instruction that fails at once keeps the run short
    p = run_cli(
        "vlinbt.run",
        "--scenario",
        "find_mouse",
        "--instruction",
        "frobnicate",
        "--motion",
        "ik",
        flag,
        target,
    )
    assert_clean_failure(p, (2,), flag, target)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("instruction", "needle"),
    [
        ("Frobnicate the flux capacitor", "unknown word 'frobnicate'"),
        ("   ", "empty"),
        ("put the remote in the box", "'remote' names a remote, but there is none in this scene"),
    ],
)
def test_instruction_that_cannot_be_grounded_is_a_clear_usage_error(instruction, needle):
    # --print-tree interprets and plans exactly as a run does, without building the world
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--instruction", instruction, "--print-tree")
    assert_clean_failure(p, (1, 2), needle)


@pytest.mark.slow
def test_an_explicitly_empty_instruction_is_refused_not_replaced():
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--instruction", "", "--print-tree")
    assert_clean_failure(p, (1, 2), "empty")


@pytest.mark.slow
def test_running_with_an_object_not_in_the_scene_fails_before_moving_and_writes_the_report(tmp_path):
    report = tmp_path / "r.json"
    p = run_cli(
        "vlinbt.run",
        "--scenario",
        "find_mouse",
        "--instruction",
        "put the stapler on the mouse pad",
        "--motion",
        "ik",
        "--no-telemetry",
        "--report",
        str(report),
    )
    assert_clean_failure(p, (1, 2), "unknown word 'stapler'", "known objects: desk")
    rep = json.loads(report.read_text())
    assert rep["success"] is False and "stapler" in rep["failure"] and rep["ticks"] == 0


# ---------------------------------------------------------------- language-model replies


@pytest.fixture(scope="module")
def good_problem() -> str:
    return write_problem(load_scenario("find_mouse").initial_scene(), ["(on mouse mouse_pad)"], name="find")


def _plan_with(script, scene=None, **kw):
    scene = scene or load_scenario("find_mouse").initial_scene()
    with ChatServer(script, delay_s=kw.pop("delay_s", 0.0)) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=kw.pop("timeout_s", 5), max_retries=0)
        return plan_instruction("find my mouse", scene, DOMAIN, interp, max_rounds=kw.pop("rounds", 2)), srv


@pytest.mark.slow
def test_prose_and_markdown_without_pddl_are_syntax_faults_fed_back(api_key):
    res, srv = _plan_with(["Sure! First open the drawers.", "```python\nprint('hello')\n```"])
    assert not res.ok and [r.category for r in res.rounds] == ["syntax", "syntax"]
    assert "rejected (syntax)" in srv.requests[1]["messages"][-1]["content"]


def test_truncated_pddl_names_the_unclosed_parenthesis(api_key, good_problem):
    res, _ = _plan_with(["```pddl\n" + good_problem[: len(good_problem) // 2]], rounds=1)
    assert not res.ok and res.category == "syntax" and "never closed" in res.message


def test_enormous_reply_is_refused_quickly(api_key, good_problem):
    t = time.perf_counter()
    with pytest.raises(LLMError, match=f"more than the {MAX_REPLY_CHARS:,}"):
        _plan_with([good_problem + "; " + "x" * (5 * MAX_REPLY_CHARS)])
    assert time.perf_counter() - t < 10


def test_deeply_nested_reply_is_a_syntax_fault_not_a_recursion_error(api_key, good_problem):
    deep = good_problem.replace("(:goal (and", "(:goal " + "(and " * 5000 + "(and").replace(
        ")))\n", ")))" + ")" * 5000 + "\n"
    )
    res, _ = _plan_with([deep], rounds=1)
    assert not res.ok and res.category == "syntax" and "nested deeper than" in res.message


def test_reply_with_a_lone_surrogate_still_plans(api_key, good_problem):
    # "\ud800" is valid JSON but cannot be written as UTF-8; it must not crash the planner's file write
    res, _ = _plan_with(["```pddl\n; caf\ud800\n" + good_problem + "```"], rounds=1)
    assert res.ok, res.message


@pytest.mark.parametrize(
    ("entry", "needle"),
    [
        ((500, b'{"error": {"message": "upstream overloaded"}}'), "answered HTTP 500"),
        ((404, b'{"error": {"message": "no such model"}}'), "answered HTTP 404"),
        ((200, b'{"id": "x", "choices": [{"message": {"content": "(def'), "invalid JSON"),
        ((200, b'{"id": "x", "object": "chat.completion", "choices": []}'), "without a message"),
    ],
)
def test_http_errors_and_broken_bodies_are_llm_errors_naming_the_endpoint(api_key, entry, needle):
    with pytest.raises(LLMError, match=needle) as info:
        _plan_with([entry])
    assert "127.0.0.1" in str(info.value) and api_key not in str(info.value)


def test_slow_endpoint_fails_within_its_timeout_through_the_executor(api_key, tmp_path):
    from vlinbt.executor import Executor, RunOptions

    report = tmp_path / "slow.json"
    with ChatServer(["never sent in time"], delay_s=30) as srv:
        opts = RunOptions(
            llm="openai",
            llm_options={"base_url": srv.url, "model": "m", "timeout_s": 1.0, "max_retries": 0},
            motion="ik",
            telemetry=False,
            report=report,
        )
        t = time.perf_counter()
        with pytest.raises(LLMError, match="did not answer within 1 s"):
            Executor(load_scenario("find_mouse"), opts).run()
        assert time.perf_counter() - t < 15
    assert "did not answer" in json.loads(report.read_text())["failure"]


@pytest.mark.slow
def test_run_cli_with_a_down_endpoint_exits_2_naming_it():
    url = closed_port_url()
    p = run_cli(
        "vlinbt.run",
        "--scenario",
        "find_mouse",
        "--llm",
        "openai",
        "--llm-base-url",
        url,
        "--llm-model",
        "m",
        "--print-tree",
    )
    assert_clean_failure(p, (2,), "cannot reach LLM endpoint", url)


@pytest.mark.slow
def test_run_cli_with_truncated_pddl_from_the_model_reports_the_syntax_fault(good_problem):
    with ChatServer(["Here:\n```pddl\n" + good_problem[:-40]]) as srv:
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
            "--print-tree",
        )
    assert_clean_failure(p, (1, 2), "planning failed (syntax)", "never closed")
    assert len(srv.requests) >= 2  # the fault went back to the model for another round


# ---------------------------------------------------------------- policy checkpoints


@pytest.mark.slow
def test_run_cli_with_a_missing_checkpoint_names_the_path(tmp_path):
    missing = tmp_path / "no_such_actor.pt"
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--checkpoint", str(missing), "--no-telemetry")
    assert_clean_failure(p, (2,), str(missing), "checkpoint not found")


def test_a_checkpoint_beside_a_planner_that_reads_none_is_refused(tmp_path):
    ckpt = tmp_path / "actor.pt"
    ckpt.write_bytes(b"")
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--motion", "line", "--checkpoint", str(ckpt))
    assert_clean_failure(p, (2,), str(ckpt), "--motion line reads no checkpoint")


def test_truncated_and_mismatched_checkpoints_are_checkpoint_errors_naming_the_path(tmp_path):
    import torch

    from vlinbt.policy.inference import ReachPolicy
    from vlinbt.policy.model import CHECKPOINT_FORMAT, Actor, NetConfig, save_actor

    good = tmp_path / "good.pt"
    save_actor(good, Actor(NetConfig(embed=16, hidden=16)))
    ReachPolicy.load(good)  # the fixture itself is a loadable checkpoint

    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=f"{truncated}: not a readable torch checkpoint"):
        ReachPolicy.load(truncated)

    wrong_weights = tmp_path / "wrong_weights.pt"
    blob = {
        "format": CHECKPOINT_FORMAT,
        "net": asdict(NetConfig()),
        "actor": Actor(NetConfig(embed=16, hidden=16)).state_dict(),
    }
    torch.save(blob, wrong_weights)
    with pytest.raises(CheckpointError, match=f"{wrong_weights}: actor weights do not fit the network"):
        ReachPolicy.load(wrong_weights)

    other_obs = tmp_path / "other_obs.pt"
    cfg = NetConfig()
    torch.save({**blob, "net": {**asdict(cfg), "frame_dim": cfg.frame_dim + 3}}, other_obs)
    with pytest.raises(CheckpointError, match=f"{other_obs}: observation shape"):
        ReachPolicy.load(other_obs)

    not_ours = tmp_path / "not_ours.pt"
    torch.save({"state_dict": {}}, not_ours)
    with pytest.raises(CheckpointError, match=f"{not_ours}: expected format"):
        ReachPolicy.load(not_ours)
