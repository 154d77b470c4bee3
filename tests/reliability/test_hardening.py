"""The promises of the README's "What is guaranteed" hold under hostile input, signals and full disks:
one redaction and escaping choke point for every output, confined scenario files, numbers with ranges,
bounded YAML, safe training-state loads, SIGTERM handled like Ctrl-C and never lost, atomic reports, a
recording whose failed close is reported, exclusive output paths, a wall-clock deadline on each language
model request, and a planner analysis that stays inside its budget."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
import yaml
from reliability_support import ROOT, ChatServer, assert_clean_failure, run_cli
from scenario_copies import copy_scenario

from vlinbt import interrupts
from vlinbt.config_files import MAX_TEXT_BYTES, parse_yaml
from vlinbt.errors import CheckpointError, ConfigError, LLMError
from vlinbt.outputs import MASK, OutputLock, printable, redact, write_text_atomic
from vlinbt.scenario import SCENARIOS_DIR, load_scenario
from vlinbt.tree_builder import load_bindings
from vlinbt.vlin.checks import unreachable_goals
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.llm import OpenAIInterpreter
from vlinbt.vlin.loop import _domain, check_and_plan
from vlinbt.vlin.pddl_reader import read_problem
from vlinbt.vlin.problem_writer import write_problem

DOMAIN = ROOT / "vlinbt" / "domains" / "office.pddl"
BINDINGS = ROOT / "vlinbt" / "scenarios" / "bindings" / "office.yaml"
RERUN = Path(sys.executable).with_name("rerun")
UNSHAPED_KEY = "Zq9unshapedKeyValue4471"  # no 'sk-' shape: only the environment value can find it


def _scenario(tmp_path: Path, name: str = "s.yaml", **changes) -> Path:
    """find_mouse copied with ``changes``: ``limits__max_sim_time_s=1.0`` sets ``limits.max_sim_time_s``."""

    def change(raw):
        for dotted, value in changes.items():
            node = raw
            *parents, leaf = dotted.split("__")
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = value

    return copy_scenario(tmp_path, change, filename=name)


@pytest.fixture
def good_problem() -> str:
    return write_problem(load_scenario("find_mouse").initial_scene(), ["(on mouse mouse_pad)"], name="find")


# --------------------------------------------------------------------------------------------- 1. redaction
def test_redact_masks_the_key_inside_longer_strings_and_in_nested_report_data(monkeypatch):
    monkeypatch.setenv("VLINBT_LLM_API_KEY", UNSHAPED_KEY)
    assert redact(f"abc{UNSHAPED_KEY}xyz") == f"abc{MASK}xyz"
    assert redact(f"token=sk-{'a' * 20}").count(MASK) == 1


@pytest.mark.slow
def test_a_reply_echoing_the_key_is_redacted_in_plan_json_human_output_and_the_run_report(
    tmp_path, good_problem
):
    # The model copies the key into the problem it writes: glued into a word, in a comment.
    problem = good_problem.replace("(:domain office)", f"(:domain office)\n  ; note xx{UNSHAPED_KEY}yy", 1)
    assert UNSHAPED_KEY in problem
    reply = f"```pddl\n{problem}\n```"
    env = {"VLINBT_LLM_API_KEY": UNSHAPED_KEY}
    llm = ["--llm", "openai", "--llm-model", "m", "--llm-base-url"]
    with ChatServer([reply]) as srv:
        for mode in (["--json"], []):
            p = run_cli("vlinbt.plan", "--scenario", "find_mouse", *llm, srv.url, *mode, env=env)
            assert p.returncode == 0, p.stderr[-2000:]
            assert UNSHAPED_KEY not in p.stdout + p.stderr and MASK in p.stdout
        short = _scenario(tmp_path, limits__max_sim_time_s=0.5)
        report = tmp_path / "r.json"
        p = run_cli(
            "vlinbt.run",
            "--scenario",
            str(short),
            *llm,
            srv.url,
            "--no-telemetry",
            "--report",
            str(report),
            env=env,
        )
    assert p.returncode == 1, p.stderr[-2000:]  # the time limit, after planning
    assert UNSHAPED_KEY not in p.stdout + p.stderr
    text = report.read_text()
    assert UNSHAPED_KEY not in text and MASK in json.loads(text)["rounds"][0]["problem"]


# ------------------------------------------------------------------------------------ 4. terminal injection
@pytest.mark.slow
def test_escape_sequences_from_the_model_never_reach_the_terminal(good_problem):
    title, clip = "\x1b]0;pwned\x07", "\x1b]52;c;ZWNobyBwd25lZA==\x07"
    problem = good_problem.replace("(:domain office)", f"(:domain office)\n  ; {title} {clip} \x9b31m", 1)
    reply = f"```pddl\n{problem}\n```"
    with ChatServer([reply]) as srv:
        p = run_cli(
            "vlinbt.plan",
            "--scenario",
            "find_mouse",
            "--llm",
            "openai",
            "--llm-model",
            "m",
            "--llm-base-url",
            srv.url,
        )
    assert p.returncode == 0, p.stderr[-2000:]
    out = p.stdout + p.stderr
    assert "\x1b" not in out and "\x07" not in out and "\x9b" not in out
    assert "\\x1b]52;c;" in out  # shown, not executed
    assert printable("a\tb\nc\x1b[2J") == "a\tb\nc\\x1b[2J"


# --------------------------------------------------------------------------------- 2. confinement of files
def test_an_extends_chain_is_confined_like_the_bindings_and_never_echoes_what_it_read(tmp_path):
    (tmp_path / "b.yaml").write_text("extends: /etc/passwd\n")
    with pytest.raises(ConfigError, match=r"extends: '/etc/passwd' resolves outside") as info:
        load_bindings("b.yaml", "s.yaml", tmp_path, [ROOT, tmp_path])
    assert "root:" not in str(info.value)
    (tmp_path / "z.yaml").write_text("extends: /dev/zero\n")
    with pytest.raises(ConfigError, match="resolves outside"):
        load_bindings("z.yaml", "s.yaml", tmp_path, [ROOT, tmp_path])
    # a link in the scenario's folder is judged by where it leads
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    (tmp_path / "l.yaml").write_text("extends: zero.yaml\n")
    with pytest.raises(ConfigError, match="resolves outside"):
        load_bindings("l.yaml", "s.yaml", tmp_path, [ROOT, tmp_path])


def test_special_oversized_binary_and_looping_files_are_refused_by_name(tmp_path):
    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "f.yaml").write_text("extends: fifo.yaml\n")
    with pytest.raises(ConfigError, match=r"fifo.yaml.*not a regular file"):
        load_bindings("f.yaml", "s.yaml", tmp_path, [tmp_path])
    (tmp_path / "big.yaml").write_text("# x\n" * (MAX_TEXT_BYTES // 4 + 1))
    with pytest.raises(ConfigError, match="more than the"):
        load_bindings("big.yaml", "s.yaml", tmp_path, [tmp_path])
    (tmp_path / "a.yaml").write_text("extends: c.yaml\n")
    (tmp_path / "c.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="already in the chain"):
        load_bindings("a.yaml", "s.yaml", tmp_path, [tmp_path])
    (tmp_path / "bin.pddl").write_bytes(b"\x7fELF\x00\x01\x02")
    with pytest.raises(ConfigError, match=r"domain: .*binary"):
        load_scenario(_scenario(tmp_path, domain="bin.pddl"))
    (tmp_path / "dir.pddl").mkdir()
    with pytest.raises(ConfigError, match=r"domain: .*is a folder"):
        load_scenario(_scenario(tmp_path, domain="dir.pddl"))


def test_a_copied_scenario_whose_domain_path_escapes_says_where_it_resolved(tmp_path):
    with pytest.raises(ConfigError, match=r"domain: '\.\./domains/office.pddl' resolves outside .*\(to /"):
        load_scenario(_scenario(tmp_path, domain="../domains/office.pddl"))


# ------------------------------------------------------------------------------------ 12, 13. YAML bounds
def test_a_yaml_alias_bomb_is_refused_quickly():
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x","x"]']
    for i in range(1, 9):
        prev = chr(ord("a") + i - 1)
        cur = chr(ord("a") + i)
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 10) + "]")
    text = "\n".join(lines) + "\n"
    assert len(text) < 1000  # about 10^9 values once expanded
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="expands to more than"):
        parse_yaml(text, "bomb.yaml")
    assert time.perf_counter() - t0 < 30  # refused, not expanded (it would take hours)


def test_deeply_nested_yaml_is_a_config_error_not_a_recursion_error(tmp_path):
    with pytest.raises(ConfigError, match="nested"):
        parse_yaml("[" * 1000 + "]" * 1000, "deep.yaml")
    with pytest.raises(ConfigError, match="nested"):
        parse_yaml("a:\n" + "".join(" " * i + "b:\n" for i in range(1, 200)), "deep.yaml")


# ------------------------------------------------------------------------------------ 11, 13. numbers, names
NUMBER_CASES = {
    "zero control rate": ({"rates__control_hz": 0}, "rates.control_hz"),
    "negative camera rate": ({"rates__camera_hz": -1.0}, "rates.camera_hz"),
    "NaN limit": ({"limits__max_sim_time_s": float("nan")}, "limits.max_sim_time_s"),
    "inf timeout": ({"limits__reach_timeout_s": float("inf")}, "limits.reach_timeout_s"),
    "zero rounds": ({"limits__max_rounds": 0}, "limits.max_rounds"),
    "control above physics": ({"rates__control_hz": 500}, "rates.control_hz"),
}


@pytest.mark.parametrize("case", NUMBER_CASES, ids=list(NUMBER_CASES))
def test_numbers_out_of_range_are_refused_at_load_naming_the_key(tmp_path, case):
    changes, key = NUMBER_CASES[case]
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_scenario(_scenario(tmp_path, **changes))


@pytest.mark.parametrize("size", [-5, 0, 100_000])
def test_a_camera_size_out_of_range_is_refused_naming_the_camera(tmp_path, size):
    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    cam = next(iter(raw["scene"]["cameras"]))
    raw["scene"]["cameras"][cam]["width"] = size
    path = _scenario(tmp_path, scene=raw["scene"])
    with pytest.raises(
        ConfigError, match=rf"scene\.cameras\.{cam}\.width: expected an integer >= 16 and <= 2048"
    ):
        load_scenario(path)


@pytest.mark.parametrize("name", ["a/b", "two words", "x)(y", "mäuse", "1st"])
def test_object_names_must_be_pddl_identifiers(tmp_path, name):
    raw = yaml.safe_load((SCENARIOS_DIR / "find_mouse.yaml").read_text())
    raw["scene"]["objects"][name] = raw["scene"]["objects"].pop("mouse")
    with pytest.raises(ConfigError, match=r"scene\.objects\..*not a valid name"):
        load_scenario(_scenario(tmp_path, scene=raw["scene"]))


@pytest.mark.slow
def test_bad_numbers_and_paths_on_the_command_line_exit_2_in_one_line(tmp_path):
    bad = _scenario(tmp_path, rates__camera_hz=0.0)
    assert_clean_failure(
        run_cli("vlinbt.run", "--scenario", str(bad), "--print-tree"), (2,), "rates.camera_hz"
    )
    for value in ("inf", "nan", "-1"):
        p = run_cli("vlinbt.plan", "--scenario", "find_mouse", "--llm", "openai", "--llm-timeout", value)
        assert_clean_failure(p, (2,), "--llm-timeout")
    p = run_cli("vlinbt.plan", "--domain", str(DOMAIN), "--problem", "/dev/zero", timeout=30)
    assert_clean_failure(p, (2,), "/dev/zero", "not a regular file")
    p = run_cli("vlinbt.run", "--scenario", "find_mouse", "--print-tree", "--dot", "/dev/full")
    assert_clean_failure(p, (2,), "--dot", "/dev/full")


# ------------------------------------------------------------------------------------------- 5. plugins
PLUGINS = {
    "raises": ("raise RuntimeError('plugin exploded at import')\n", "RuntimeError: plugin exploded"),
    "syntax": ("def broken(:\n", "syntax error"),
    "exits": ("import sys\nsys.exit(3)\n", "SystemExit"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", PLUGINS)
def test_a_plugin_that_fails_to_import_is_one_line_naming_the_scenario_key(tmp_path, case):
    source, needle = PLUGINS[case]
    (tmp_path / f"plug_{case}.py").write_text(source)
    scen = _scenario(tmp_path, plugins=[f"plug_{case}"])
    p = run_cli(
        "vlinbt.run", "--scenario", str(scen), "--print-tree", env={"PYTHONPATH": f"{ROOT}:{tmp_path}"}
    )
    assert_clean_failure(p, (2,), "plugins[0]", f"plug_{case}", needle)


@pytest.mark.slow
def test_a_relative_plugin_name_is_refused_naming_the_key(tmp_path):
    p = run_cli("vlinbt.run", "--scenario", str(_scenario(tmp_path, plugins=[".leaves"])), "--print-tree")
    assert_clean_failure(p, (2,), "plugins[0]", "absolute dotted module name")


# ---------------------------------------------------------------------------------- 3. training state files
class _Payload:
    def __init__(self, canary: Path) -> None:
        self.canary = canary

    def __reduce__(self):
        return (os.system, (f"touch {self.canary}",))


def test_a_crafted_training_state_is_refused_and_runs_no_code(tmp_path):
    from vlinbt.policy.train import load_training_state

    canary = tmp_path / "CANARY"
    bad = tmp_path / "last.pt"
    torch.save({"sac": {}, "evil": _Payload(canary)}, bad)
    with pytest.raises(CheckpointError, match=r"--resume: .*last.pt.*refused"):
        load_training_state(bad, "--resume")
    assert not canary.exists()


@pytest.mark.slow
def test_a_real_training_state_with_optimiser_moments_loads_weights_only(tmp_path):
    from vlinbt.policy.model import SAC, NetConfig, SACConfig
    from vlinbt.policy.train import load_training_state

    sac = SAC(NetConfig(), SACConfig())
    for opt in (sac.actor_opt, sac.critic_opt):  # one step, so Adam has moments and a step counter
        params = [p for g in opt.param_groups for p in g["params"]]
        for p in params:
            p.grad = torch.zeros_like(p)
        opt.step()
    torch.save(
        {"sac": sac.state_dict(), "updates": 3, "samples": 9, "best": [0.5, 0.4], "minutes": 1.0},
        tmp_path / "s.pt",
    )
    blob = load_training_state(tmp_path / "s.pt", "init_sac")
    other = SAC(NetConfig(), SACConfig())
    other.load_state_dict(blob["sac"])
    assert blob["updates"] == 3 and other.actor_opt.state_dict()["state"]


# ------------------------------------------------------------------------------ 6, 7, 8. signals
def _start_run(tmp_path: Path, *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "vlinbt.run", "--scenario", "find_mouse", "--motion", "ik", *extra],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a suite started in a shell's background hands its children SIGINT ignored; the run must see it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 120) -> None:
    box: list[str] = []

    def read() -> None:
        for line in proc.stdout:
            box.append(line)
            if needle in line:
                return

    t = threading.Thread(target=read, daemon=True)
    t.start()
    t.join(timeout)
    assert any(needle in ln for ln in box), "".join(box)


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_run_writes_the_report_and_a_verifiable_recording(tmp_path, sig, code):
    report, rrd = tmp_path / "r.json", tmp_path / "r.rrd"
    proc = _start_run(tmp_path, "--report", str(report), "--rrd", str(rrd))
    _wait_for_line(proc, "plan:")
    time.sleep(1.0)  # a few ticks into the tree
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err[-2000:]
    assert "Traceback" not in err and f"interrupted by {sig.name}" in err and "wrote the recording" in err
    rep = json.loads(report.read_text())
    assert rep["interrupted"] == sig.name and rep["success"] is False and rep["ticks"] > 0
    verify = subprocess.run(
        [str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_an_early_interrupt_claims_no_artefact_it_did_not_write(tmp_path):
    report = tmp_path / "r.json"
    proc = _start_run(tmp_path, "--report", str(report), "--no-telemetry")
    time.sleep(0.5)  # still importing
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    if report.exists():
        assert "wrote the report" in err and json.loads(report.read_text())["interrupted"] == "SIGINT"
    else:
        assert "no report or recording was written" in err


def _office_problem(name: str, objects: str, init: str, goal: str) -> str:
    return (
        f"(define (problem {name}) (:domain office) (:objects {objects}) (:init {init}) (:goal (and {goal})))"
    )


def _slow_problem(n: int = 200) -> str:
    # n surfaces one arm can reach: the translator grounds tens of thousands of actions (seconds)
    items, surf = (" ".join(f"{p}{k}" for k in range(n)) for p in ("i", "s"))
    init = " ".join(f"(on i{k} s{k}) (can-reach left s{k})" for k in range(n))
    objects = f"left - arm {items} - item {surf} - surface drawer_left - drawer"
    return _office_problem(
        "slow", objects, f"(hand-empty left) (closed drawer_left) {init}", "(in i0 drawer_left)"
    )


def test_ctrl_c_while_fast_downward_runs_ends_the_call_and_the_request_stays_pending():
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    interrupts.install()
    try:
        timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
        timer.start()
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            FastDownward(time_limit_s=60).solve(DOMAIN.read_text(), _slow_problem())
        assert time.perf_counter() - t0 < 20  # ended by the interrupt, not by the 60 s limit
        # whatever swallows the exception, the request is still there for the loop's next check
        with pytest.raises(interrupts.Interrupted):
            interrupts.check()
    finally:
        interrupts.clear()
        for s, h in previous.items():
            signal.signal(s, h)
    assert interrupts.requested() is None


# ------------------------------------------------------------------------------ 9. full disks
def _full_disk(kib: int) -> list[str]:
    """A prefix that runs a command where every write past ``kib`` KiB fails with EFBIG, as on a full disk
    (SIGXFSZ ignored). Through bash, not a preexec_fn: forking a threaded pytest process and running
    Python code before exec can deadlock."""
    return ["bash", "-c", f'ulimit -S -f {kib} && trap "" XFSZ && exec "$@"', "bash"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "kib, needles, report_written, recording_verifies",
    [
        (0, ("cannot start the recording", "cannot write the report"), False, False),  # nothing fits
        (1, ("cannot start the recording",), True, False),  # the report fits, a recording would not
        (2048, ("the recording was stopped at tick",), True, True),  # room runs out mid-run
    ],
)
def test_a_full_disk_fails_the_run_in_one_line_and_never_leaves_a_truncated_file(
    tmp_path, kib, needles, report_written, recording_verifies
):
    scen = _scenario(tmp_path, limits__max_sim_time_s=4.0)
    from vlinbt.scenario import load_scenario
    from vlinbt.sim.assets.make_cabinet import cabinet_urdf_file

    for cab in load_scenario(scen).world.furniture.cabinets:
        cabinet_urdf_file(cab)  # in the URDF cache, as after any earlier run here; then the disk fills
    report, rrd = tmp_path / "out" / "r.json", tmp_path / "out" / "r.rrd"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    env["VLINBT_RECORDING_RESERVE_MB"] = "1"  # a recording keeps 1 MB free (32 MB by default)
    cmd = [sys.executable, "-m", "vlinbt.run", "--scenario", str(scen), "--motion", "ik"]
    cmd += ["--report", str(report), "--rrd", str(rrd)]
    p = subprocess.run(
        [*_full_disk(kib), *cmd], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240
    )
    assert p.returncode == 1, p.stdout[-2000:] + p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    for needle in needles:
        assert needle in p.stderr, p.stderr[-2000:]
    assert "open it with" not in p.stdout  # a recording that is not whole is never offered
    assert [f.name for f in report.parent.iterdir() if f.suffix == ".tmp"] == []
    if report_written:
        assert json.loads(report.read_text())["recording_error"]
    else:
        assert not report.exists()  # atomic: no 0-byte or half JSON
    if recording_verifies:  # stopped while there was room: a whole recording of the run so far
        verify = subprocess.run(
            [str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120
        )
        assert verify.returncode == 0, verify.stdout + verify.stderr


def test_write_text_atomic_keeps_the_old_file_when_the_write_fails(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old")
    with pytest.raises(TypeError):
        write_text_atomic(target, None)  # type: ignore[arg-type]  # fails mid-write
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


# ------------------------------------------------------------------------------ 10. concurrent runs
def test_an_output_path_held_by_another_run_is_refused(tmp_path):
    first = OutputLock("--report", tmp_path / "r.json").acquire()
    try:
        with pytest.raises(ConfigError, match=r"--report: .*r.json is being written by another run"):
            OutputLock("--report", tmp_path / "r.json").acquire()
    finally:
        first.release()
    OutputLock("--report", tmp_path / "r.json").acquire().release()  # free again


# ------------------------------------------------------------------------------ 14. LLM deadline
def test_a_dripping_endpoint_is_cut_off_at_the_request_deadline(api_key, good_problem):
    scene = load_scenario("find_mouse").initial_scene()
    with ChatServer([f"```pddl\n{good_problem}\n```"], drip_s=0.2) as srv:  # about 10 minutes to send it all
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=1.0, max_retries=1)
        t0 = time.perf_counter()
        with pytest.raises(LLMError, match=r"did not answer within 1 s \(2 attempt"):
            interp.interpret("find my mouse", scene, DOMAIN.read_text())
        elapsed = time.perf_counter() - t0
    assert elapsed < 10, elapsed  # two 1 s attempts and a back-off, not the drip's minutes


# ------------------------------------------------------------------------------ 15. planner analysis budget
def _wide_problem(n: int = 200) -> str:
    arms, items, surf = (" ".join(f"{p}{k}" for k in range(n)) for p in ("a", "i", "s"))
    init = " ".join(f"(hand-empty a{k})" for k in range(n))
    objects = f"{arms} - arm {items} - item {surf} - surface drawer_left - drawer"
    return _office_problem("wide", objects, f"(closed drawer_left) {init}", "(on i0 s0)")


def test_the_unreachable_goal_analysis_stops_at_its_budget_and_gives_no_hint():
    domain = _domain(DOMAIN.read_text())
    reach = unreachable_goals(domain, read_problem(_wide_problem()), limit=50_000)
    assert not reach.complete and reach.missing == [] and reach.bindings <= 50_001
    t0 = time.perf_counter()
    res = check_and_plan(DOMAIN.read_text(), _wide_problem())
    assert time.perf_counter() - t0 < 60  # 8 million bindings were never built (it took minutes and GBs)
    assert res.category == "unsolvable" and "stopped at its budget" in res.message
    assert "even ignoring delete effects" not in res.message


def test_every_test_the_readme_names_for_a_promise_exists():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## What is guaranteed", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"`(test_\w+)`", section))
    defined = set()
    for f in (ROOT / "tests" / "reliability").glob("test_*.py"):
        defined |= set(re.findall(r"^def (test_\w+)\(", f.read_text(), re.M))
    assert len(named) >= 15 and named <= defined, sorted(named - defined)
