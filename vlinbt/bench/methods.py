"""The four methods of the paper's Tables I and II, each the same executor built from other parts.

``METHODS`` maps a method name to a factory ``(scenario_name, seed, MethodSettings) -> RunOptions``:

- ``vlin_rrt`` (the paper's VLIN-RRT): VLIN task planning, motion by OMPL RRT-Connect executed open loop.
  A target that moves (the guard re-targets the running Reach) means planning the motion again, and the
  executor charges every RRT planning time to sim time (the arms wait): the planner's CPU time, so the
  row does not depend on what else the machine runs.
- ``rl_only`` (RL-Only): the RL motion planner runs a fixed, hand-written action sequence per scenario
  (``vlinbt.bench.baselines.FixedPlan``, the run's task planner); no VLIN, no replanning. Its Reach leaves still follow perception (the policy
  takes the current target pose), but it cannot adapt when the hidden object is elsewhere: for find_mouse
  it always opens the left drawer; for dynamic_pick_place it picks the remote with the right arm and puts
  it in the box.
- ``vla_only`` (VLA-Only): VLIN plans and every perception change is escalated to a VLIN replan
  (``vlinbt.bench.baselines.EscalateOnMove``: an object seen to move, other than the item in a hand or in a
  drawer, which move because the robot carries them or pulls the drawer); motion by open-loop joint
  waypoints planned once per goal.
- ``vlinbt`` (Ours): VLIN + reach leaves + guards (re-target without replanning) + escalation only when a
  subtask fails; the default ``RunOptions``, whose motion is ``vlinbt.motion.DEFAULT_MOTION`` (``line``, the
  analytic prior: the learned residual did not beat it, issue 24).

Language-model latency. The rule-based interpreter answers in milliseconds and the executor does not
advance sim time while it plans, so a language model's response time is *modelled*: ``llm_latency_s``
sim seconds during which the arms hold still, per VLIN call (``vlinbt.bench.baselines.ModelledLatency``
wraps the VLIN task planner). It is a
model, not a measurement. The presets are ``ttft_s + output_tokens / tokens_per_s`` for a PDDL problem of
about 400 output tokens from a ~2k-token prompt:

- ``gpt-4o`` (default): 0.39 s time to first token and 81 output tokens/s, the OpenAI figures on
  Artificial Analysis' GPT-4o (May '24) provider page (artificialanalysis.ai/models/gpt-4o-2024-05-13/
  providers); 0.39 + 400 / 81 = 5.3 s. It agrees with a developer's benchmark of 4-6 s for 500 tokens
  (michaeljohnpena.com/blog/2024-05-08-gpt4o-speed-improvements). The optimistic case for VLA-only.
- ``deepseek-r1`` (the paper's LLM): 9.7 s to first token as reported for DeepSeek-R1 deployments
  (a reasoning phase precedes the answer), then ~50 output tokens/s, the DeepSeek API speed Artificial
  Analysis reported after the V3 launch; 9.7 + 400 / 50 = 17.7 s. Guides to the DeepSeek API quote 10-60 s
  per reasoning request (theneuralbase.com/deepseek-api/learn/advanced/latency-benchmarking), so this is
  at the low end.

The latency applies to every method that calls VLIN (``vlin_rrt``, ``vla_only``, ``vlinbt``): they share
the interpreter, and what separates them is how often they call it (find_mouse's drawer search replans in
all three). ``rl_only`` never calls it. The executor charges the first plan (which every VLIN method makes
once, so it is why RL-only's hand-written plan starts 5.3 s earlier) and every replan. With a real endpoint (``llm="openai"``) the interpreter's own wall time is
what the model costs; it is reported per run (``planning_ms``) but not charged to sim time, so the modelled
latency is set to 0 then unless given explicitly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from vlinbt.bench.baselines import EscalateOnMove, FixedPlan, ModelledLatency
from vlinbt.errors import ConfigError
from vlinbt.executor import RunOptions
from vlinbt.motion import DEFAULT_MOTION

__all__ = [
    "METHODS",
    "METHOD_MOTION",
    "VLIN_METHODS",
    "FIXED_PLANS",
    "LLM_LATENCY_MODELS",
    "LlmLatencyModel",
    "MethodSettings",
    "make_options",
    "method_llm_latency_s",
]


@dataclass(frozen=True)
class LlmLatencyModel:
    """Response time of a language model writing one PDDL problem: ``ttft_s + output_tokens / tokens_per_s``."""

    ttft_s: float
    tokens_per_s: float
    output_tokens: int = 400
    source: str = ""

    @property
    def seconds(self) -> float:
        return self.ttft_s + self.output_tokens / self.tokens_per_s


LLM_LATENCY_MODELS: dict[str, LlmLatencyModel] = {
    "gpt-4o": LlmLatencyModel(
        0.39,
        81.0,
        source="Artificial Analysis, GPT-4o (May '24) providers page: OpenAI TTFT 0.39 s, 81 tok/s",
    ),
    "deepseek-r1": LlmLatencyModel(
        9.71, 50.0, source="DeepSeek-R1 TTFT 9.71 s (reported); DeepSeek API ~50 tok/s (Artificial Analysis)"
    ),
    "none": LlmLatencyModel(0.0, 1.0, output_tokens=0, source="no language-model wait"),
}

# The motion planner that defines each method. ``MethodSettings.motion_override`` replaces the reach
# planner's (``rl`` or the default) only, not VLIN-RRT's or VLA-Only's.
METHOD_MOTION: dict[str, str] = {
    "vlin_rrt": "rrt",
    "rl_only": "rl",
    "vla_only": "waypoints",
    "vlinbt": DEFAULT_MOTION,
}
_REACH_MOTIONS = frozenset({"rl", DEFAULT_MOTION})
VLIN_METHODS = frozenset({"vlin_rrt", "vla_only", "vlinbt"})

# RL-only's hand-written action sequences: the action names and arguments of vlinbt/domains/office.pddl.
FIXED_PLANS: dict[str, list[tuple[str, list[str]]]] = {
    "find_mouse": [
        ("open-drawer", ["left", "drawer_left"]),
        ("inspect", ["drawer_left", "mouse"]),
        ("pick-from-drawer", ["left", "mouse", "drawer_left"]),
        ("place", ["left", "mouse", "mouse_pad"]),
    ],
    "dynamic_pick_place": [
        ("pick", ["right", "remote", "desk"]),
        ("put-in", ["right", "remote", "box"]),
    ],
}


@dataclass
class MethodSettings:
    """What the bench's command line changes for every method of a run."""

    motion_override: str | None = None  # replaces the reach planner of vlinbt and rl_only (e.g. "rl", "ik")
    llm_latency_s: float = field(default_factory=lambda: LLM_LATENCY_MODELS["gpt-4o"].seconds)
    llm_latency_for: frozenset[str] = VLIN_METHODS  # which methods wait for the language model
    llm: str = "rule"
    llm_options: dict[str, Any] = field(default_factory=dict)
    checkpoint: str | None = None
    max_wall_s: float | None = None


def _motion(method: str, s: MethodSettings) -> str:
    m = METHOD_MOTION[method]
    return s.motion_override if (m in _REACH_MOTIONS and s.motion_override) else m


def method_llm_latency_s(method: str, settings: MethodSettings) -> float:
    """Sim seconds each of the method's task plans waits for the modelled language model."""
    if method == "rl_only":
        return 0.0  # no language model at all
    return settings.llm_latency_s if method in settings.llm_latency_for else 0.0


def _base(method: str, seed: int, s: MethodSettings) -> RunOptions:
    latency = method_llm_latency_s(method, s)
    return RunOptions(
        seed=seed,
        llm=s.llm,
        llm_options=dict(s.llm_options),
        motion=_motion(method, s),
        checkpoint=s.checkpoint,
        telemetry=False,
        task_planner=(lambda scenario, vlin: ModelledLatency(vlin, latency)) if latency > 0 else None,
        max_wall_s=s.max_wall_s,
    )


def _vlin_rrt(scenario: str, seed: int, s: MethodSettings) -> RunOptions:
    return _base("vlin_rrt", seed, s)


def _rl_only(scenario: str, seed: int, s: MethodSettings) -> RunOptions:
    if scenario not in FIXED_PLANS:
        raise ConfigError(
            f"rl_only: no fixed action sequence for scenario {scenario!r} "
            f"(vlinbt/bench/methods.py FIXED_PLANS has: {', '.join(FIXED_PLANS)})"
        )
    opt = _base("rl_only", seed, s)
    steps = FIXED_PLANS[scenario]
    opt.task_planner = lambda sc, vlin: FixedPlan(steps)
    return opt


def _vla_only(scenario: str, seed: int, s: MethodSettings) -> RunOptions:
    opt = _base("vla_only", seed, s)
    opt.escalation = lambda sc: EscalateOnMove([o.name for o in sc.world.objects])
    return opt


def _vlinbt(scenario: str, seed: int, s: MethodSettings) -> RunOptions:
    return _base("vlinbt", seed, s)


# name -> factory(scenario_name, seed, settings) -> RunOptions, in the paper's column order
METHODS: dict[str, Callable[[str, int, MethodSettings], RunOptions]] = {
    "vlin_rrt": _vlin_rrt,
    "rl_only": _rl_only,
    "vla_only": _vla_only,
    "vlinbt": _vlinbt,
}


def make_options(method: str, scenario: str, seed: int, settings: MethodSettings | None = None) -> RunOptions:
    """The RunOptions of one method's run of ``scenario`` with ``seed``."""
    if method not in METHODS:
        raise ConfigError(f"--methods: unknown method {method!r} (known: {', '.join(METHODS)})")
    return METHODS[method](scenario, seed, settings or MethodSettings())
