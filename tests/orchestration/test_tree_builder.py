"""The plan -> tree compiler: structure, guards, causal-link parallelism and compile-time errors that
name the action and the file."""

from __future__ import annotations

import py_trees
import pytest

from vlinbt.behaviours import GoalLeaf, PullDrawer, Reach, TargetGuard
from vlinbt.errors import ConfigError
from vlinbt.scenario import DOMAINS_DIR, SCENARIOS_DIR
from vlinbt.tree_builder import compile_plan, independent_groups, load_bindings
from vlinbt.vlin.pddl_reader import read_domain

DOMAIN = read_domain((DOMAINS_DIR / "office.pddl").read_text())
BINDINGS_FILE = SCENARIOS_DIR / "bindings" / "office.yaml"
FIND_MOUSE_PLAN = [
    ("open-drawer", ["left", "drawer_left"]),
    ("inspect", ["drawer_left", "mouse"]),
    ("pick-from-drawer", ["left", "mouse", "drawer_left"]),
    ("place", ["left", "mouse", "mouse_pad"]),
]


@pytest.fixture(scope="module")
def bindings():
    return load_bindings(str(BINDINGS_FILE), "test", SCENARIOS_DIR)


def test_plan_compiles_to_memory_sequence_of_action_subtrees(bindings):
    root = compile_plan(FIND_MOUSE_PLAN, bindings, DOMAIN)
    assert isinstance(root, py_trees.composites.Sequence) and root.memory
    assert [c.name for c in root.children] == [
        "(open-drawer left drawer_left)",
        "(inspect drawer_left mouse)",
        "(pick-from-drawer left mouse drawer_left)",
        "(place left mouse mouse_pad)",
    ]
    assert all(isinstance(c, py_trees.composites.Sequence) and c.memory for c in root.children)


def test_reach_to_a_perceived_object_is_guarded_and_relative_reach_is_not(bindings):
    root = compile_plan(FIND_MOUSE_PLAN, bindings, DOMAIN)
    pick = root.children[2].children[0]  # the Pick template inside the action subtree
    guards = [c for c in pick.children if isinstance(c, TargetGuard)]
    assert [g.watch for g in guards] == ["mouse", "mouse"]
    lift = [c for c in pick.children if isinstance(c, Reach)]
    # from a drawer: up past its walls, out along it (clear of the cabinet's top), then up
    assert [r.target.kind for r in lift] == ["lift", "out_of", "lift"]
    assert lift[1].target.subject == "drawer_left"
    assert all(r.holding == "mouse" for r in lift)


def test_the_drawer_pull_is_a_goal_leaf_but_no_reach(bindings):
    """The recording draws the goal of every running GoalLeaf: Reach and PullDrawer both are one."""
    root = compile_plan([("open-drawer", ["left", "drawer_left"])], bindings, DOMAIN)
    pulls = [n for n in root.iterate() if isinstance(n, PullDrawer)]
    assert len(pulls) == 1 and not isinstance(pulls[0], Reach) and isinstance(pulls[0], GoalLeaf)
    assert pulls[0].arm == "left" and pulls[0].goal is None  # no goal before it starts
    assert all(isinstance(n, GoalLeaf) for n in root.iterate() if isinstance(n, Reach))


def test_parameters_are_substituted_into_leaves(bindings):
    root = compile_plan([("pick", ["right", "remote", "desk"])], bindings, DOMAIN)
    reaches = [n for n in root.iterate() if isinstance(n, Reach)]
    assert {r.arm for r in reaches} == {"right"}
    assert reaches[0].target.subject == "remote"


def test_independent_steps_of_different_arms_run_in_parallel(bindings):
    plan = [
        ("open-drawer", ["left", "drawer_left"]),
        ("open-drawer", ["right", "drawer_right"]),
        ("inspect", ["drawer_left", "mouse"]),
    ]
    assert independent_groups(plan, DOMAIN) == [[0, 1], [2]]
    root = compile_plan(plan, bindings, DOMAIN)
    assert isinstance(root.children[0], py_trees.composites.Parallel)
    assert len(root.children[0].children) == 2


def test_causally_linked_steps_stay_in_sequence():
    # the place needs the holding that the pick adds (same arm anyway); open-drawer then pick-from-drawer by
    # another arm needs (open drawer_middle): a causal link
    plan = [
        ("open-drawer", ["left", "drawer_middle"]),
        ("pick-from-drawer", ["right", "mouse", "drawer_middle"]),
    ]
    assert independent_groups(plan, DOMAIN) == [[0], [1]]
    same_arm = [("open-drawer", ["left", "drawer_left"]), ("open-drawer", ["left", "drawer_middle"])]
    assert independent_groups(same_arm, DOMAIN) == [[0], [1]]


def _bindings(raw):
    return load_bindings(raw, "custom.yaml")


@pytest.mark.parametrize(
    "raw, plan, pattern",
    [
        (
            {"pick": {"params": ["arm", "item", "surface"], "steps": [{"Wait": {"duration_s": 1}}]}},
            [("place", ["left", "mouse", "mouse_pad"])],
            r"custom\.yaml: bindings: no binding for plan action 'place'",
        ),
        (
            {"pick": {"params": ["arm", "item", "surface"], "steps": [{"Teleport": {"arm": "$arm"}}]}},
            [("pick", ["left", "mouse", "desk"])],
            r"custom\.yaml: bindings\.pick\.steps\[0\].*unknown behaviour 'Teleport'",
        ),
        (
            {
                "pick": {
                    "params": ["arm", "item", "surface"],
                    "steps": [{"Gripper": {"arm": "$arm", "widht": 0.08}}],
                }
            },
            [("pick", ["left", "mouse", "desk"])],
            r"bindings\.pick\.steps\[0\]: Gripper: unknown parameter 'widht'",
        ),
        (
            {"pick": {"params": ["arm", "item", "surface"], "steps": [{"Gripper": {"arm": "$arm"}}]}},
            [("pick", ["left", "mouse", "desk"])],
            r"bindings\.pick\.steps\[0\]: Gripper: missing parameter 'width'",
        ),
        (
            {"pick": {"params": ["arm", "item"], "steps": [{"Wait": {"duration_s": 1}}]}},
            [("pick", ["left", "mouse", "desk"])],
            r"bindings\.pick\.params: 2 parameters, but the domain's pick takes 3",
        ),
        (
            {
                "pick": {
                    "params": ["arm", "item", "surface"],
                    "steps": [{"Gripper": {"arm": "$hand", "width": 0}}],
                }
            },
            [("pick", ["left", "mouse", "desk"])],
            r"bindings\.pick\.steps\[0\]: unknown parameter \$hand",
        ),
        (
            {
                "pick": {
                    "params": ["arm", "item", "surface"],
                    "steps": [{"Reach": {"arm": "$arm", "target": {"fly": 1}}}],
                }
            },
            [("pick", ["left", "mouse", "desk"])],
            r"bindings\.pick\.steps\[0\]: target: expected exactly one of",
        ),
    ],
    ids=[
        "no-binding",
        "unknown-leaf",
        "wrong-parameter",
        "missing-parameter",
        "arity",
        "unknown-variable",
        "bad-target",
    ],
)
def test_compile_errors_name_the_action_and_the_file(raw, plan, pattern):
    with pytest.raises(ConfigError, match=pattern):
        compile_plan(plan, _bindings(raw), DOMAIN)


def test_malformed_binding_file_is_rejected():
    with pytest.raises(ConfigError, match=r"custom\.yaml: bindings\.pick: expected keys params"):
        _bindings({"pick": ["Gripper"]})


# --- property-based: the compiler never fails with anything but the project's own error ----------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_OBJECTS = [
    "left",
    "right",
    "mouse",
    "remote",
    "desk",
    "mouse_pad",
    "box",
    "drawer_left",
    "drawer_middle",
    "drawer_right",
]
_BY_TYPE = {
    "arm": ["left", "right"],
    "item": ["mouse", "remote"],
    "surface": ["desk", "mouse_pad"],
    "drawer": ["drawer_left", "drawer_middle", "drawer_right"],
    "container": ["box", "drawer_left"],
    "box": ["box"],
}


@st.composite
def valid_steps(draw):
    name = draw(st.sampled_from(sorted(DOMAIN.actions)))
    args = [draw(st.sampled_from(_BY_TYPE.get(t, _OBJECTS))) for _, t in DOMAIN.actions[name].params]
    return (name, args)


junk = st.one_of(
    st.none(),
    st.integers(),
    st.text(max_size=8),
    st.tuples(st.text(max_size=12), st.lists(st.sampled_from(_OBJECTS), max_size=5)),
    st.tuples(
        st.sampled_from(sorted(DOMAIN.actions)),
        st.lists(st.one_of(st.integers(), st.text(max_size=4)), max_size=4),
    ),
    st.lists(st.text(max_size=5), max_size=3),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(valid_steps(), min_size=1, max_size=6))
def test_any_valid_plan_compiles(bindings, plan):
    root = compile_plan(plan, bindings, DOMAIN)
    n_steps = sum(
        len(c.children) if isinstance(c, py_trees.composites.Parallel) else 1 for c in root.children
    )
    assert n_steps == len(plan)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(valid_steps(), junk), min_size=1, max_size=5))
def test_malformed_plans_raise_only_the_project_error(bindings, plan):
    try:
        compile_plan(plan, bindings, DOMAIN)
    except ConfigError as exc:
        assert str(exc)


def test_hands_come_down_onto_items_and_places_from_straight_above():
    """The final Reach onto an item's grasp or a release pose carries ``descend_lead``: a diagonal descent
    into an open drawer pushed it shut with the learned policy (find_mouse seed 4), and a held item
    dragged across a pad moves the pad."""
    from vlinbt.behaviours.templates import pick, place, put_in

    finals = 0
    for leaves in (
        pick("left", "mouse"),
        place("right", "mouse", "mouse_pad"),
        put_in("right", "remote", "box"),
    ):
        for step in leaves:
            kind, kw = step.leaf, step.params
            target = kw.get("target", {})
            if kind == "Reach" and not target.get("offset") and {"grasp", "place_on", "put_in"} & set(target):
                finals += 1
                assert kw.get("descend_lead", 0) > 0, step.name
    assert finals == 3
