"""Check + plan a problem, and the feedback loop interpreter -> checks -> Fast Downward, at most N rounds.

The executor calls ``plan_instruction`` when it plans and replans, and ``check_and_plan`` for a problem
it already has. Both return results, never raise, for a problem that is bad; they raise VlinbtError only
for what the user must fix (an unparseable domain, an instruction that names no known object, an
unreachable LLM endpoint).
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path

from vlinbt.config_files import read_text_file
from vlinbt.errors import PlanningError
from vlinbt.vlin.arm_assignment import assign_nearer_arms
from vlinbt.vlin.checks import Fault, check_problem, simulate_plan, unreachable_goals
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.interpreter import Interpreter, Round
from vlinbt.vlin.pddl_reader import Domain, PddlSyntaxError, read_domain
from vlinbt.vlin.scene import SceneDescription

__all__ = ["CheckResult", "PlanResult", "check_and_plan", "plan_instruction", "load_domain"]

log = logging.getLogger(__name__)

Plan = list[tuple[str, list[str]]]


@dataclass
class CheckResult:
    """The verdict on one problem.

    ok:        passed the checks, Fast Downward found a plan and the plan replays to the goal.
    category:  None when ok, else one of ``vlinbt.vlin.checks.CATEGORIES``.
    message:   why it was rejected, naming the symbol (and line) at fault; "" when ok.
    plan:      [(action, [args...]), ...], empty unless ok.
    timings_ms: {"check", "planner", "translate", "search", "validate"}.
    """

    ok: bool
    category: str | None
    message: str
    plan: Plan = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)


@dataclass
class PlanResult:
    """The outcome of ``plan_instruction``: the last round's verdict plus every round."""

    ok: bool
    category: str | None
    message: str
    plan: Plan
    rounds: list[Round]
    problem: str

    def to_dict(self) -> dict:
        """The CLI's JSON: {ok, category, message, plan, rounds, problem}."""
        return {
            "ok": self.ok,
            "category": self.category,
            "message": self.message,
            "plan": [[name, list(args)] for name, args in self.plan],
            "rounds": [r.to_dict() for r in self.rounds],
            "problem": self.problem,
        }


@functools.lru_cache(maxsize=16)
def _domain(text: str) -> Domain:
    try:
        return read_domain(text)
    except PddlSyntaxError as exc:
        raise PlanningError(f"domain: {exc}") from None


def load_domain(path: str | Path) -> str:
    """Read a domain file and check that it parses; return its text."""
    p = Path(path)
    text = read_text_file(p, str(p), "domain")  # a regular UTF-8 file under the size cap
    try:
        _domain(text)
    except PlanningError as exc:
        raise PlanningError(f"{p}: {exc}") from None
    return text


@functools.lru_cache(maxsize=4)
def _default_planner() -> FastDownward:
    return FastDownward()


def check_and_plan(
    domain_text: str,
    problem_text: str,
    planner: FastDownward | None = None,
    scene_objects: Collection[str] | None = None,
    scene: SceneDescription | None = None,
) -> CheckResult:
    """Check ``problem_text`` against the domain layer by layer, plan it, and replay the plan.

    ``scene_objects`` (the scene's object and arm names), when given, are the only objects the problem
    may declare. With the ``scene``, the plan's arms are renamed so that each works nearer its base
    (``vlinbt.vlin.arm_assignment``; its time counts in ``validate``).
    """
    t0 = time.perf_counter()
    domain = _domain(domain_text)
    prob, fault = check_problem(domain, problem_text, scene_objects)
    t1 = time.perf_counter()
    timings = {"check": (t1 - t0) * 1000}
    if fault is not None:
        return CheckResult(False, fault.category, fault.message, timings_ms=timings)
    fd = (planner or _default_planner()).solve(domain_text, problem_text)
    t2 = time.perf_counter()
    timings.update(planner=(t2 - t1) * 1000, translate=fd.translate_ms, search=fd.search_ms)
    if fd.status != "plan":
        fault = _planner_fault(domain, prob, fd.status, fd.message)
        return CheckResult(False, fault.category, fault.message, timings_ms=timings)
    why = simulate_plan(domain, prob, fd.plan)
    plan = fd.plan
    if why is None and scene is not None:
        plan = assign_nearer_arms(fd.plan, scene, domain, prob)
    timings["validate"] = (time.perf_counter() - t2) * 1000
    if why is not None:
        # Not the problem's fault; reported as unsolvable so the loop cannot act on a wrong plan.
        msg = f"Fast Downward's plan does not replay on the problem: {why}"
        return CheckResult(False, "unsolvable", msg, timings_ms=timings)
    return CheckResult(True, None, "", plan, timings_ms=timings)


def _unplaced(prob, missing: list[str]) -> list[str]:
    """The items of the unreachable goal atoms that :init places nowhere: no on, in, maybe-in or holding
    fact names them (a lost item with no place left to look in)."""
    placed = set()
    for lit in prob.init:
        pred, *args = lit.atom
        if pred in ("on", "in", "maybe-in") and args:
            placed.add(args[0])
        elif pred == "holding" and len(args) == 2:
            placed.add(args[1])
    items = [n for n, t in prob.objects.items() if str(t) == "item"]
    named = [n for n in items if any(f" {n} " in f" {m.strip('()')} " for m in missing)]
    return [n for n in named if n not in placed]


def _planner_fault(domain: Domain, prob, status: str, message: str) -> Fault:
    if status in ("timeout", "memory"):
        # A resource limit, time or memory: the same remedy (a simpler problem or a larger limit).
        return Fault("timeout", message)
    if status == "unsolvable":
        reach = unreachable_goals(domain, prob)
        if not reach.complete:
            hint = (
                f"; the reachability analysis stopped at its budget ({reach.bindings:,} action bindings), "
                "so no hint on which goal atom is out of reach"
            )
        elif reach.missing:
            hint = (
                f"; even ignoring delete effects no action sequence makes {' '.join(reach.missing)} true "
                f"(check the :init facts that action needs, e.g. can-reach, open/closed, maybe-in)"
            )
            lost = _unplaced(prob, reach.missing)
            if lost:
                closed = any(lit.atom[0] == "closed" for lit in prob.init)
                hint += (
                    f"; {', '.join(lost)} {'is' if len(lost) == 1 else 'are'} nowhere known: not seen, not held"
                    + (
                        ", and no closed drawer is left to search (every drawer is open and seen without it)"
                        if not closed
                        else ", with no drawer it may be in (no maybe-in fact)"
                    )
                )
        else:
            hint = (
                "; every goal atom is reachable on its own, so the goals conflict or need an arm that is busy"
            )
        return Fault("unsolvable", message + hint)
    # The checks above should have caught what the translator rejects; keep its words if not.
    return Fault("syntax", message)


def plan_instruction(
    instruction: str,
    scene: SceneDescription,
    domain_path: str | Path,
    interpreter: Interpreter,
    max_rounds: int = 3,
    planner: FastDownward | None = None,
) -> PlanResult:
    """Interpret, check and plan; feed each rejection back to the interpreter, at most ``max_rounds``.

    Every problem is checked against the scene too: it may declare only the scene's objects and arms.

    Stops early when the interpreter repeats a problem it already wrote (a deterministic interpreter
    cannot do better). Raises VlinbtError from the interpreter (unknown word, LLM unreachable).
    """
    if max_rounds < 1:
        raise PlanningError(f"max_rounds must be at least 1, got {max_rounds}")
    domain_text = load_domain(domain_path)
    in_scene = frozenset([*scene.arms, *(o.name for o in scene.objects)])
    rounds: list[Round] = []
    for k in range(1, max_rounds + 1):
        t0 = time.perf_counter()
        problem = interpreter.interpret(instruction, scene, domain_text, list(rounds))
        t1 = time.perf_counter()
        if any(r.problem == problem for r in rounds):
            log.info("round %d: %s repeated a rejected problem; stopping", k, interpreter.name)
            break
        res = check_and_plan(domain_text, problem, planner, in_scene, scene)
        t2 = time.perf_counter()
        timings = {"interpret": (t1 - t0) * 1000, **res.timings_ms}
        rnd = Round(k, problem, res.ok, res.category, res.message, (t2 - t0) * 1000, timings)
        rounds.append(rnd)
        log.info("round %d (%s): %s %s", k, interpreter.name, "ok" if res.ok else res.category, res.message)
        if res.ok:
            return PlanResult(True, None, "", res.plan, rounds, problem)
    last = rounds[-1]
    note = "" if len(rounds) == max_rounds else f" (stopped after {len(rounds)} round(s): problem repeated)"
    return PlanResult(False, last.category, last.message + note, [], rounds, last.problem)
