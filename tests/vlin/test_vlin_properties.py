"""Properties over many generated inputs: the interpreter and the reader fail only with project errors."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vlinbt.catalogue import builtin_catalogue
from vlinbt.errors import VlinbtError
from vlinbt.vlin.checks import check_problem
from vlinbt.vlin.interpreter import InstructionError
from vlinbt.vlin.pddl_reader import PddlSyntaxError, read_domain, read_problem
from vlinbt.vlin.problem_writer import write_problem
from vlinbt.vlin.rule_based import Lexicon, ground_goal

DOMAIN = read_domain((Path(__file__).resolve().parents[2] / "vlinbt" / "domains" / "office.pddl").read_text())
PHRASES = sorted(" ".join(k) for k in Lexicon.load().with_catalogue(builtin_catalogue()).phrases) + [
    "drawer_left",
    "mouse_pad",
    "box",
    "it",
    ",",
]
WORDS = st.lists(
    st.one_of(st.sampled_from(PHRASES), st.from_regex(r"[a-z]{1,8}", fullmatch=True)), max_size=12
)
SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@SETTINGS
@given(words=WORDS)
def test_any_instruction_grounds_to_valid_goals_or_a_clear_error(words, pick_place_scene):
    text = " ".join(words)
    try:
        goal = ground_goal(text, pick_place_scene)
    except InstructionError as exc:
        assert str(exc)  # always says something
        return
    assert goal
    # Whatever it grounds passes every static layer but possibly goal-already-true.
    _, fault = check_problem(DOMAIN, write_problem(pick_place_scene, goal))
    assert fault is None or fault.category == "goal-already-true", fault


@SETTINGS
@given(
    parts=st.lists(
        st.sampled_from(["(", ")", "a", "b", " ", "-", "?x", ":objects", ";", "\n", "define"]), max_size=40
    )
)
def test_reader_rejects_garbage_with_a_syntax_error_only(parts):
    text = "".join(parts)
    try:
        read_problem(text)
    except PddlSyntaxError as exc:
        assert isinstance(exc, VlinbtError) and str(exc)


@SETTINGS
@given(cut=st.integers(min_value=1, max_value=400))
def test_truncated_problem_is_a_syntax_fault(cut, pick_place_scene):
    text = write_problem(pick_place_scene, ["(in remote box)"])
    prob, fault = check_problem(DOMAIN, text[: min(cut, len(text) - 1)])
    assert fault is not None and fault.category == "syntax"
