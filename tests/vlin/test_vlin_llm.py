"""The LLM interpreter against a scripted chat-completions server on 127.0.0.1 (stdlib http.server)."""

from __future__ import annotations

import json
import logging
import socket
import time
from pathlib import Path

import pytest
from chat_server import ChatServer

from vlinbt.errors import LLMError
from vlinbt.vlin.llm import ENV_API_KEY, OpenAIInterpreter, build_messages, extract_problem
from vlinbt.vlin.loop import plan_instruction
from vlinbt.vlin.problem_writer import write_problem

DOMAIN = Path(__file__).resolve().parents[2] / "vlinbt" / "domains" / "office.pddl"
SECRET = "sk-test-5ecret-d0-not-leak-42"


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(ENV_API_KEY, SECRET)
    return SECRET


def _good(scene) -> str:
    return write_problem(scene, ["(on mouse mouse_pad)"], name="find")


def test_prose_wrapped_problem_is_extracted_and_planned(find_mouse_scene):
    reply = (
        "<think>The mouse is hidden (so (maybe-in ...)) and must end (on mouse mouse_pad).</think>\n"
        "Sure! Here is the problem:\n\n```pddl\n" + _good(find_mouse_scene) + "```\n"
        "It uses (maybe-in mouse d) for each drawer (closed ones)."
    )
    with ChatServer([reply]) as srv:
        interp = OpenAIInterpreter(srv.url, "test-model", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp)
    assert res.ok, res.message
    assert res.plan[-1][1][1:] == ["mouse", "mouse_pad"]
    assert len(srv.requests) == 1
    assert srv.requests[0]["max_tokens"] >= 8192
    assert srv.headers[0]["authorization"] == f"Bearer {SECRET}"  # sent, but only to the endpoint


def test_feedback_loop_converges_and_sends_back_the_fault(find_mouse_scene):
    good = _good(find_mouse_scene)
    typo = good.replace("(on mouse mouse_pad)", "(on mouse mousepad)")
    wrong_type = good.replace("(on mouse mouse_pad)", "(on mouse drawer_left)")
    replies = [
        "Here you go:\n```\n" + typo + "```",
        "Corrected (I hope): " + wrong_type + " Note (this) is final.",
        "```pddl\n" + good + "```",
    ]
    with ChatServer(replies) as srv:
        interp = OpenAIInterpreter(srv.url, "test-model", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp, max_rounds=3)
    assert res.ok, res.message
    assert [r.category for r in res.rounds] == ["undefined-object", "type-mismatch", None]
    assert all(r.latency_ms > 0 for r in res.rounds)
    second = srv.requests[1]["messages"][-1]["content"]
    assert "undefined-object" in second and "'mousepad'" in second
    third = srv.requests[2]["messages"][-1]["content"]
    assert "type-mismatch" in third and "drawer_left" in third
    # The model sees its own rejected answers, in order.
    assert srv.requests[2]["messages"][2]["content"].count("mousepad") >= 1


def test_loop_gives_up_after_max_rounds_with_the_last_fault(find_mouse_scene):
    bad = _good(find_mouse_scene).replace("(hand-empty left)", "(hand-empty lefty)")
    worse = bad.replace("(closed drawer_left)", "(closed drawer_lft)")
    with ChatServer([bad, worse, bad]) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp, max_rounds=2)
    assert not res.ok and res.category == "undefined-object" and "'lefty'" in res.message
    assert len(res.rounds) == 2 and len(srv.requests) == 2


def test_goal_checks_feed_back_invented_objects_and_relations_the_domain_lacks(find_mouse_scene):
    good = _good(find_mouse_scene)
    # The example's stapler, declared and given a place, so only the scene can tell it is not there.
    invented = good.replace("mouse - item", "mouse stapler - item").replace(
        "(on mouse mouse_pad)", "(on stapler mouse_pad)"
    )
    invented = invented.replace("(hand-empty left)", "(hand-empty left) (on stapler desk)")
    next_to = good.replace("(on mouse mouse_pad)", "(next-to mouse mouse_pad)")
    belief_goal = good.replace("(on mouse mouse_pad)", "(maybe-in mouse drawer_left)")
    with ChatServer([invented, next_to, belief_goal, good]) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp, max_rounds=4)
    assert res.ok, res.message
    assert [r.category for r in res.rounds] == ["not-in-scene", "undefined-predicate", "goal-relation", None]
    fed_back = [req["messages"][-1]["content"] for req in srv.requests[1:]]
    assert "rejected (not-in-scene)" in fed_back[0] and "'stapler'" in fed_back[0]
    assert "mouse_pad" in fed_back[0]  # the scene's objects, to pick from
    assert "'next-to'" in fed_back[1] and "predicates: can-reach, closed" in fed_back[1]
    assert (
        "'maybe-in'" in fed_back[2]
        and "goal relations: closed, hand-empty, holding, in, on, open" in fed_back[2]
    )


def test_loop_stops_when_the_model_repeats_a_rejected_problem(find_mouse_scene):
    bad = _good(find_mouse_scene).replace("(hand-empty left)", "(hand-empty lefty)")
    with ChatServer([bad, "Again:\n" + bad, bad]) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp, max_rounds=3)
    assert not res.ok and len(res.rounds) == 1 and len(srv.requests) == 2
    assert "repeated" in res.message


def test_closed_port_gives_a_clear_error_quickly(find_mouse_scene, domain_text):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    interp = OpenAIInterpreter(f"http://127.0.0.1:{port}/v1", "m", timeout_s=2, max_retries=0)
    t0 = time.perf_counter()
    with pytest.raises(LLMError, match="cannot reach LLM endpoint http://127.0.0.1") as exc:
        interp.interpret("find my mouse", find_mouse_scene, domain_text)
    assert time.perf_counter() - t0 < 2.0
    assert SECRET not in str(exc.value)


def test_hanging_endpoint_times_out_within_its_limit(find_mouse_scene, domain_text):
    with ChatServer(["(too late)"], delay_s=30) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=0.5, max_retries=0)
        t0 = time.perf_counter()
        with pytest.raises(LLMError, match="did not answer within 0.5 s") as exc:
            interp.interpret("find my mouse", find_mouse_scene, domain_text)
        elapsed = time.perf_counter() - t0
    assert elapsed < 2.0
    assert SECRET not in str(exc.value)


def test_api_key_never_reaches_messages_or_logs(find_mouse_scene, domain_text, caplog, capsys):
    caplog.set_level(logging.DEBUG)  # every logger, openai's and httpx's included
    errors = []
    with ChatServer([(401, '{"error": {"message": "bad auth header {auth}"}}')]) as srv:
        try:
            OpenAIInterpreter(srv.url, "m", timeout_s=2, max_retries=0).interpret(
                "find it", find_mouse_scene, domain_text
            )
        except LLMError as exc:
            errors.append(exc)
    with ChatServer([(500, '{"error": {"message": "bad auth header {auth}"}}')]) as srv:
        try:
            OpenAIInterpreter(srv.url, "m", timeout_s=2, max_retries=0).interpret(
                "find it", find_mouse_scene, domain_text
            )
        except LLMError as exc:
            errors.append(exc)
    assert len(errors) == 2
    assert "rejected the API key" in str(errors[0])
    assert "HTTP 500" in str(errors[1])
    for exc in errors:
        assert SECRET not in str(exc) and SECRET not in repr(exc)
        assert exc.__cause__ is None and exc.__suppress_context__  # no chained exception holding it
    out = capsys.readouterr()
    assert SECRET not in caplog.text and SECRET not in out.out and SECRET not in out.err
    assert SECRET not in repr(OpenAIInterpreter("http://x/v1", "m"))


def test_missing_endpoint_or_model_names_the_variable(monkeypatch):
    monkeypatch.delenv("VLINBT_LLM_BASE_URL", raising=False)
    monkeypatch.delenv("VLINBT_LLM_MODEL", raising=False)
    with pytest.raises(Exception, match="VLINBT_LLM_BASE_URL"):
        OpenAIInterpreter.from_env()
    monkeypatch.setenv("VLINBT_LLM_BASE_URL", "http://127.0.0.1:9/v1")
    with pytest.raises(Exception, match="VLINBT_LLM_MODEL"):
        OpenAIInterpreter.from_env()


def test_prompt_holds_domain_scene_instruction_and_one_example(find_mouse_scene, domain_text):
    msgs = build_messages("find my mouse", find_mouse_scene, domain_text)
    user = msgs[1]["content"]
    assert "(define (domain office)" in user and "find my mouse" in user
    assert "(maybe-in mouse drawer_left)" in user and "(can-reach right drawer_right)" in user
    assert user.count("Example answer") == 1


@pytest.mark.parametrize(
    "answer",
    [
        "(define (problem p) (:domain office))",
        "Sure.\n```pddl\n(define (problem p) (:domain office))\n```\nDone (really).",
        "```lisp\n; note (unbalanced (\n(define (problem p) (:domain office))\n```",
        "<think>maybe (define (problem wrong))</think>The answer: (define (problem p) (:domain office)) ok (x)",
        "Text (with parens) then (DEFINE (problem p) (:domain office)) and more ) text",
    ],
)
def test_extract_problem_cuts_the_define_block(answer):
    assert extract_problem(answer).lower() == "(define (problem p) (:domain office))"


def test_answer_without_pddl_becomes_a_syntax_fault_for_the_next_round(find_mouse_scene):
    with ChatServer(["I am not sure what you mean.", "```pddl\n" + _good(find_mouse_scene) + "```"]) as srv:
        interp = OpenAIInterpreter(srv.url, "m", timeout_s=5, max_retries=0)
        res = plan_instruction("find my mouse", find_mouse_scene, DOMAIN, interp)
    assert res.ok and res.rounds[0].category == "syntax"
    assert "expected '('" in srv.requests[1]["messages"][-1]["content"]


def test_cli_plans_through_the_llm_endpoint_from_env(find_mouse_scene):
    import os
    import subprocess
    import sys

    from vlinbt.scenario import load_scenario

    scene = load_scenario("find_mouse").initial_scene()
    reply = "Answer:\n```pddl\n" + write_problem(scene, ["(on mouse mouse_pad)"]) + "```"
    root = Path(__file__).resolve().parents[2]
    with ChatServer([reply]) as srv:
        env = {**os.environ, "PYTHONPATH": str(root), "VLINBT_LLM_BASE_URL": srv.url, "VLINBT_LLM_MODEL": "m"}
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "vlinbt.plan",
                "--scenario",
                "find_mouse",
                "--llm",
                "openai",
                "--json",
                "-v",
            ],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["ok"] and out["plan"][-1][1][1:] == ["mouse", "mouse_pad"]
    assert srv.requests[0]["model"] == "m"
    assert SECRET not in p.stdout + p.stderr  # -v logs each round; the key is not among them
