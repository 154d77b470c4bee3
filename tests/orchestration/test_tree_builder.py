"""The plan -> tree compiler: structure, guards, per-arm chains ordered by causal links and compile-time errors that
name the action and the file."""

from __future__ import annotations

import py_trees
import pytest

from vlinbt.behaviours import GoalLeaf, PullDrawer, Reach, TargetGuard
from vlinbt.errors import ConfigError
from vlinbt.scenario import DOMAINS_DIR, SCENARIOS_DIR
from vlinbt.tree_builder import AwaitSteps, SharedSpaces, chain_steps, compile_plan, load_bindings
from vlinbt.tree_builder.builder import step_label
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


TWO_GOALS_PLAN = [
    ("pick", ["right", "remote", "desk"]),
    ("pick", ["left", "mouse", "desk"]),
    ("place", ["left", "mouse", "mouse_pad"]),
    ("put-in", ["right", "remote", "box"]),
]


def _chains(root):
    """The per-arm chains under the plan's Parallel: arm name -> the names of its children."""
    (arms,) = root.children
    assert isinstance(arms, py_trees.composites.Parallel)
    return {c.name: [n.name for n in c.children] for c in arms.children}


def test_two_goals_compile_to_one_chain_per_arm_with_no_wait_between_them(bindings):
    """No causal link joins the arms' goals: each arm's place follows its own pick, not the other arm's."""
    root = compile_plan(TWO_GOALS_PLAN, bindings, DOMAIN)
    assert _chains(root) == {
        "right arm": ["(pick right remote desk)", "(put-in right remote box)"],
        "left arm": ["(pick left mouse desk)", "(place left mouse mouse_pad)"],
    }
    assert not [n for n in root.iterate() if isinstance(n, AwaitSteps)]


def test_sequential_order_makes_one_chain_wait_for_the_other(bindings):
    root = compile_plan(TWO_GOALS_PLAN, bindings, DOMAIN, order="sequential")
    chains = _chains(root)
    assert chains["right arm"] == ["(pick right remote desk)", "(put-in right remote box)"]
    assert chains["left arm"][0] == "wait for (put-in right remote box) [sequential]"
    (wait,) = [n for n in root.iterate() if isinstance(n, AwaitSteps)]
    assert [s.name for s in wait.steps] == ["(put-in right remote box)"] and wait.arm == "left"


def test_a_cross_arm_causal_link_is_a_wait_leaf_before_the_dependent_step(bindings):
    # the right arm opens the drawer the left arm puts the remote in, then closes it after the put-in
    plan = [
        ("pick", ["left", "remote", "desk"]),
        ("open-drawer", ["right", "drawer_middle"]),
        ("put-in", ["left", "remote", "drawer_middle"]),
        ("close-drawer", ["right", "drawer_middle"]),
    ]
    chains = _chains(compile_plan(plan, bindings, DOMAIN))
    assert chains == {
        "left arm": [
            "(pick left remote desk)",
            "wait for (open-drawer right drawer_middle) [open drawer_middle]",
            "(put-in left remote drawer_middle)",
        ],
        "right arm": [
            "(open-drawer right drawer_middle)",
            "wait for (put-in left remote drawer_middle) [open drawer_middle]",
            "(close-drawer right drawer_middle)",
        ],
    }


def test_two_arms_in_one_drawer_or_neighbouring_drawers_take_turns_in_plan_order():
    plan = [
        ("pick-from-drawer", ["left", "mouse", "drawer_left"]),
        ("pick-from-drawer", ["right", "remote", "drawer_left"]),
        ("open-drawer", ["left", "drawer_right"]),
    ]
    shared = SharedSpaces.row(["drawer_left", "drawer_middle", "drawer_right"])
    split = chain_steps(plan, DOMAIN, shared)
    assert split.chains == {"left": [0, 2], "right": [1]}
    assert [(d.before, d.why) for d in split.deps[1]] == [(0, "space drawer_left")]
    assert split.deps[2] == []  # the far drawer is free while the right hand is in the left one
    # neighbours clash, drawers two apart do not
    near = [("open-drawer", ["left", "drawer_left"]), ("open-drawer", ["right", "drawer_middle"])]
    far = [("open-drawer", ["left", "drawer_left"]), ("open-drawer", ["right", "drawer_right"])]
    assert [d.why for d in chain_steps(near, DOMAIN, shared).deps[1]] == ["space drawer_middle"]
    assert chain_steps(far, DOMAIN, shared).deps[1] == []
    assert chain_steps(near, DOMAIN).deps[1] == []  # no shared spaces given: only causal links order


def test_an_armless_step_joins_the_chain_of_the_arm_it_follows(bindings):
    plan = [
        ("open-drawer", ["right", "drawer_right"]),
        ("pick", ["left", "mouse", "desk"]),
        ("inspect", ["drawer_right", "remote"]),
        ("pick-from-drawer", ["left", "remote", "drawer_right"]),
    ]
    split = chain_steps(plan, DOMAIN)
    assert split.chains == {"right": [0, 2], "left": [1, 3]}
    # the left arm waits for the inspect only: the inspect itself waited for the drawer's opening
    assert [(d.before, d.why) for d in split.deps[3]] == [(2, "in remote drawer_right")]


def _acyclic(split) -> bool:
    """No step waits, through chain order and dependencies, on itself (a deadlock)."""
    edges = {i: {d.before for d in ds} for i, ds in split.all_deps.items()}
    for steps in split.chains.values():
        for a, b in zip(steps, steps[1:]):
            edges[b].add(a)
    state: dict[int, int] = {}

    def visit(i: int) -> bool:
        if state.get(i) == 1:
            return False
        if state.get(i) == 2:
            return True
        state[i] = 1
        ok = all(visit(j) for j in edges[i])
        state[i] = 2
        return ok

    return all(visit(i) for i in edges)


@pytest.mark.parametrize("order", ["partial", "sequential"])
def test_no_chain_waits_on_itself_through_the_other_arm(order):
    shared = SharedSpaces.row(["drawer_left", "drawer_middle", "drawer_right"])
    tangled = [  # the left chain needs the right's open-drawer, the right needs the left's put-in
        ("pick", ["left", "remote", "desk"]),
        ("open-drawer", ["right", "drawer_middle"]),
        ("put-in", ["left", "remote", "drawer_middle"]),
        ("close-drawer", ["right", "drawer_middle"]),
    ]
    for plan in (TWO_GOALS_PLAN, tangled, TWO_GOALS_PLAN + [("open-drawer", ["right", "drawer_left"])]):
        assert _acyclic(chain_steps(plan, DOMAIN, shared, order))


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
    labels = {step_label((name, list(args))) for name, args in plan}
    compiled = [n for n in root.iterate() if n.name in labels and isinstance(n, py_trees.composites.Sequence)]
    assert len(compiled) == len(plan)  # every step once, in one chain or the plan's sequence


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
