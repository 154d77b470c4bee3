"""The executor: one control loop that owns sim time and ties the rooms together.

Each control tick: step physics -> perception update when a frame is due -> tree.tick() (guards first,
then the running leaves) -> post-tick telemetry. Root FAILURE escalates: VLIN replans from the perceived
state plus what was learned, and the plan's subtree is replaced between ticks (bounded replans). Root
SUCCESS ends the run; every atom of the planned goal, checked on ground truth (``vlinbt.goal_evaluator``),
decides success for the report.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from vlinbt import interrupts
from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.leaves import Reach
from vlinbt.behaviours.registry import import_module_leaves
from vlinbt.config_files import read_text_file
from vlinbt.errors import ConfigError, ResourceError, VlinbtError
from vlinbt.geometry import top_down_quat
from vlinbt.goal_evaluator import evaluate_goal, goal_atoms, literals
from vlinbt.motion import check_motion_planner, make_motion_planner
from vlinbt.outputs import redact_data, write_text_atomic
from vlinbt.ports import FailureReason
from vlinbt.scenario import MAX_TOP_DOWN_REACH_M, Scenario, allowed_roots, object_kind, restrict_reach
from vlinbt.sim.world import DRAWER_NAMES, World
from vlinbt.tree_builder import ControlTree, compile_plan, load_bindings
from vlinbt.tree_builder.builder import step_label
from vlinbt.vlin.interpreter import make_interpreter
from vlinbt.vlin.loop import PlanResult, plan_instruction
from vlinbt.vlin.pddl_reader import PddlSyntaxError, read_domain
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = [
    "RunOptions",
    "RunReport",
    "Executor",
    "describe_scene",
    "restrict_reach",
    "MAX_TOP_DOWN_REACH_M",
]

PROGRESS_EVERY = 15  # ticks between progress calls (0.5 s of sim time at 30 Hz)
_RUNNING = Status.RUNNING  # a module constant: Status.RUNNING is an attribute lookup on the Enum class


@dataclass
class RunOptions:
    """How to run a scenario (the CLI's flags)."""

    seed: int = 0
    instruction: str | None = None
    llm: str = "rule"
    llm_options: dict[str, Any] = field(default_factory=dict)
    motion: str = "rl"
    checkpoint: str | None = None
    rrd: Path | None = None
    spawn: bool = False
    telemetry: bool = True
    gui: bool = False
    realtime: bool = False
    report: Path | None = None
    escalate_on_move: bool = False  # VLA-only baseline: every perceived move is a replan
    fixed_plan: list[tuple[str, list[str]]] | None = None  # RL-only baseline: no VLIN, no replanning
    llm_latency_s: float = 0.0  # simulated language-model latency added per replan (VLA-only model)
    max_wall_s: float | None = None
    log: Callable[[str], None] | None = None
    # called every PROGRESS_EVERY ticks with (sim time s, the running leaf's name, replans so far)
    progress: Callable[[float, str, int], None] | None = None


@dataclass
class RunReport:
    scenario: str
    seed: int
    instruction: str
    success: bool
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    ticks: int = 0
    plan: list[str] = field(default_factory=list)  # the first plan
    plans: list[list[str]] = field(default_factory=list)
    final_plan: list[str] = field(default_factory=list)  # the last plan: the one that ran to the end
    # each goal atom on ground truth: {atom, holds, measured, why} (vlinbt.goal_evaluator)
    goal: list[dict] = field(default_factory=list)
    replans: list[dict] = field(default_factory=list)
    retargets: int = 0
    retarget_log: list[dict] = field(default_factory=list)
    collisions: int = 0
    final_pos_error_m: float | None = None
    failure: str | None = None
    motion: str = "rl"
    interpreter: str = "rule"
    rounds: list[dict] = field(default_factory=list)
    planning_ms: list[float] = field(default_factory=list)
    # sim time spent waiting for the modelled language model (RunOptions.llm_latency_s)
    llm_wait_s: float = 0.0
    policy_ms_median: float | None = None
    realtime_overruns: int = 0
    rrd: str | None = None
    # the signal that stopped the run ("SIGINT", "SIGTERM"), else None
    interrupted: str | None = None
    # the recording could not be finished (a full disk, say): why; None when it was written or not asked for
    recording_error: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def write(self, path: Path) -> None:
        """Write the report as JSON, redacted, atomically (a temporary file renamed over ``path``).

        Raises OSError (a full disk, a read-only folder); the target then holds its old content or nothing.
        """
        data = redact_data(json.loads(json.dumps(self.to_dict(), default=_json_default)))
        write_text_atomic(path, json.dumps(data, indent=2) + "\n")


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def describe_scene(
    scenario: Scenario,
    perception,
    ctx: RunContext | None,
    sim_time: float,
    stuck: set[str] | frozenset[str] = frozenset(),
) -> SceneDescription:
    """The scene as perception and the run's own records tell it (never ground truth). ``stuck``: drawers
    that failed to open in this run; no arm is told it can reach them, so no plan opens them again."""
    holding = ctx.holding if ctx else {a.name: None for a in scenario.world.arms}
    checked = set(ctx.checked_empty) if ctx else set()
    objects = [SceneObject("desk", "desk", "surface", position=(0.4, 0.0, 0.0))]
    for d in DRAWER_NAMES:
        est = perception.drawer(d)
        is_open = bool(est is not None and est.opening is not None and est.opening > 0.10)
        objects.append(SceneObject(d, "drawer", "drawer", is_open=is_open))
    for o in scenario.world.objects:
        kind = object_kind(o.cls)
        est = perception.estimate(o.name)
        held = o.name in holding.values()
        known = est is not None and (est.visible or sim_time - est.stamp < 5.0)
        objects.append(
            SceneObject(
                o.name,
                o.cls,
                kind,
                visible=bool(known or held),
                position=tuple(float(v) for v in est.position) if est is not None else None,
                on=None
                if held or not known or kind != "item"
                else (est.on or (None if est.inside else "desk")),
                inside=None if held or not known else est.inside,
            )
        )
    # A drawer that jammed after opening far enough to be seen open needs no more pulling: only one still
    # seen closed is kept out of reach (else a 15 cm stall would hide the mouse behind an open drawer).
    stuck = {d for d in stuck if not any(o.name == d and o.is_open for o in objects)}
    notes = [f"{d} checked, empty" for d in sorted(checked)]
    notes += [f"{d} is stuck and will not open" for d in sorted(stuck)]
    present = {o.name for o in objects}
    scene = SceneDescription(
        arms=[a.name for a in scenario.world.arms],
        objects=objects,
        reach={k: [n for n in v if n in present and n not in stuck] for k, v in scenario.reach.items()},
        holding=holding,
        checked_empty=checked,
        notes=notes,
    )
    return restrict_reach(scene, scenario)


class Executor:
    """Runs one scenario for one seed. ``run()`` always returns a report (and writes it and the recording
    when asked), also when the task fails or is interrupted."""

    def __init__(self, scenario: Scenario, options: RunOptions):
        self.sc = scenario
        self.opt = options
        self._trace = None  # the telemetry's TickTrace for this run's ticks
        self._tree: ControlTree | None = None
        # the tree's Reach nodes (per tree and replan) and the running ones (per telemetry tree revision)
        self._reaches_of, self._reaches_replans, self._reaches = None, -1, []
        self._running_revision, self._running = None, []
        self._object_names = [o.name for o in scenario.world.objects]  # and what it logs of the scene
        self._truth_of: tuple[Any, Any] = (None, None)  # (world, its ground-truth pose reader)
        self._goals_logged: tuple[Any, dict[str, Any]] = (None, {})  # (telemetry, arm -> goal it was given)
        # an explicit --instruction "" is an empty instruction, not "use the scenario's"
        self.instruction = scenario.instruction if options.instruction is None else options.instruction
        if not self.instruction.strip():
            raise ConfigError("instruction: empty; say what the robots should do")
        self.domain_text = read_text_file(scenario.domain_path, str(scenario.path), "domain")
        try:
            self.domain = read_domain(self.domain_text)
        except PddlSyntaxError as exc:
            raise ConfigError(f"{scenario.domain_path}: {exc}") from None
        for i, module in enumerate(scenario.plugins):
            import_module_leaves(module, f"{scenario.path}: plugins[{i}]")
        self.bindings = load_bindings(
            scenario.bindings, str(scenario.path), scenario.path.parent, allowed_roots(scenario.path)
        )
        self.interpreter = make_interpreter(options.llm, **options.llm_options)
        check_motion_planner(options.motion)
        self.report = RunReport(
            scenario.name,
            scenario.seed,
            self.instruction,
            False,
            motion=options.motion,
            interpreter=options.llm,
        )
        self._log = options.log or (lambda text: None)
        self.stuck_drawers: set[str] = set()  # learned: drawers that did not open
        self._goal: list = []  # the goal literals of the latest plan (the evaluator checks them)
        self._goal_rejected = False  # the interpreted goal was not the scenario's expected one
        self.report_written = False  # run() wrote options.report
        self.report_error: str | None = None  # why it could not

    # ------------------------------------------------------------------ planning
    def _plan(self, scene: SceneDescription) -> PlanResult:
        t = time.perf_counter()
        result = plan_instruction(
            self.instruction, scene, self.sc.domain_path, self.interpreter, self.sc.limits["max_rounds"]
        )
        self.report.planning_ms.append((time.perf_counter() - t) * 1000.0)
        self.report.rounds.extend(r.to_dict() for r in result.rounds)
        for r in result.rounds:
            self.telemetry.event(
                "interpreter",
                f"round {r.index}: {'ok' if r.ok else r.category} {r.message}".strip(),
                "INFO" if r.ok else "WARN",
            )
        if result.ok or result.category == "goal-already-true":
            self._goal = goal_atoms(result.problem)  # what the evaluator checks at the end
        if result.ok:
            steps = [step_label(s) for s in result.plan]
            self.report.plans.append(steps)
            self.report.final_plan = steps
            self.telemetry.document("pddl/problem", result.problem)
            self.telemetry.document("pddl/plan", "\n".join(steps))
            self.telemetry.event("plan", " ".join(steps))
            self._log("plan: " + " ".join(steps))
        return result

    # ------------------------------------------------------------------ run
    def run(self) -> RunReport:
        wall0 = time.perf_counter()
        opt, sc = self.opt, self.sc
        from vlinbt.perception import Perception, PerceptionConfig
        from vlinbt.telemetry import Telemetry

        rrd = opt.rrd
        try:
            self.telemetry = Telemetry(
                "vlinbt",
                rrd_path=rrd,
                spawn=opt.spawn,
                enabled=opt.telemetry and (rrd is not None or opt.spawn),
                cameras=[c.name for c in sc.world.cameras],
            )
        except ResourceError as exc:  # the run goes on unrecorded; the report and the exit code say so
            self.report.recording_error = str(exc)
            self.telemetry = Telemetry(enabled=False)
            rrd = None
        self.report.rrd = str(rrd) if rrd else None
        world = None
        try:
            world = World(sc.world, seed=sc.seed, gui=opt.gui)
            perception = Perception(world.cameras, PerceptionConfig.from_scenario(sc))
            motion = make_motion_planner(opt.motion, world.robots, opt.checkpoint)
            self._run_loop(world, perception, motion, wall0)
        except KeyboardInterrupt as exc:
            signame = signal.Signals(getattr(exc, "signum", signal.SIGINT)).name
            self.report.failure = f"interrupted ({signame})"
            self.report.interrupted = signame
            self.telemetry.event("result", f"interrupted by {signame}", "WARN")
            raise
        except VlinbtError as exc:
            self.report.failure = f"error: {exc}"
            self.telemetry.event("result", f"error: {exc}", "ERROR")
            raise
        finally:
            self._finish(world, wall0)
        return self.report

    def _finish(self, world: World | None, wall0: float) -> None:
        """Evaluate, close the recording and the world, write the report; each step runs even if one
        before it failed, and a step's own failure is recorded, never raised over the run's exception."""
        with interrupts.deferred():
            self._finish_steps(world, wall0)

    def _finish_steps(self, world: World | None, wall0: float) -> None:
        opt = self.opt
        self.report.wall_time_s = time.perf_counter() - wall0
        try:
            if world is not None:
                self._evaluate(world)
        finally:
            self.telemetry.event(
                "result",
                json.dumps(
                    {
                        k: getattr(self.report, k)
                        for k in (
                            "success",
                            "sim_time_s",
                            "ticks",
                            "retargets",
                            "collisions",
                            "final_pos_error_m",
                            "failure",
                            "interrupted",
                        )
                    },
                    default=_json_default,
                ),
                "INFO" if self.report.success else "WARN",
            )
            self.telemetry.close()
            if self.telemetry.close_error is not None:
                self.report.recording_error = self.telemetry.close_error
            if world is not None:
                world.close()
            if opt.report:
                try:
                    self.report.write(opt.report)
                    self.report_written = True
                except OSError as exc:
                    self.report_error = f"cannot write the report {opt.report}: {exc.strerror or exc}"

    def _expected_goal(self) -> list[str] | None:
        """The scenario's ``success:`` as goal atoms, when it applies: not for an ``--instruction`` of the
        user's own, which is checked against its own goal."""
        if self.sc.success is None or self.opt.instruction is not None:
            return None
        kind, item, place = self.sc.success
        return [f"({'on' if kind == 'placed_on' else 'in'} {item} {place})"]

    def _evaluate(self, world: World) -> None:
        """Check the planned goal on ground truth, atom by atom (``vlinbt.goal_evaluator``)."""
        gt = world.ground_truth()
        rep = self.report
        rep.sim_time_s = world.sim_time
        goal = self._goal
        if not goal and self.opt.fixed_plan is not None and self._expected_goal():
            goal = literals(self._expected_goal())
        drawers = set(DRAWER_NAMES)
        boxes = {o.name for o in self.sc.world.objects if object_kind(o.cls) == "box"}
        try:
            checks = evaluate_goal(gt, goal, drawers, boxes)
        except Exception as exc:  # the world may be gone after a crash; the report still gets written
            checks = []
            rep.failure = rep.failure or f"evaluation failed: {type(exc).__name__}: {exc}"
        rep.goal = [c.to_dict() for c in checks]
        rep.success = (
            bool(checks)
            and all(c.holds for c in checks)
            and not self._goal_rejected
            and rep.interrupted is None
        )
        rep.final_pos_error_m = next(
            (c.measured["distance_xy_m"] for c in checks if "distance_xy_m" in c.measured), None
        )
        if rep.success:
            rep.failure = None
        elif rep.failure is None:
            missed = [c.atom + (f" ({c.why})" if c.why else "") for c in checks if not c.holds]
            rep.failure = "goal not met: " + ("; ".join(missed) if missed else "no goal was planned")

    def _run_loop(self, world: World, perception, motion, wall0: float) -> None:
        sc, opt, rep, tel = self.sc, self.opt, self.report, self.telemetry
        rates, limits = sc.rates, sc.limits
        substeps = max(1, rates["physics_hz"] // rates["control_hz"])
        control_dt = substeps / rates["physics_hz"]
        tick = 0
        ctx = RunContext(
            robots=world.robots,
            perception=perception,
            motion=motion,
            clock=lambda: world.sim_time,
            tick=lambda: tick,
            control_dt=control_dt,
            limits=dict(limits),
            events=tel.event,
            park_poses={
                a.name: (
                    np.array([a.base[0] + 0.25, a.base[1] + (0.17 if a.base[1] > 0 else -0.17), 0.38]),
                    top_down_quat(0.0),
                )
                for a in sc.world.arms
            },
        )
        self.ctx = ctx
        # draws the robots now
        self._trace = tel.tick_trace(world.arm_names, world.client, world.bodies, ctx.stats.policy_ms)

        def step_world() -> None:
            nonlocal tick
            world.step(substeps)
            tick += 1
            tel.set_time(tick, world.sim_time)
            frames = perception.update(world.sim_time)
            if frames:
                ctx.stats.last_frame_wall_s, ctx.stats.last_frame_tick = time.perf_counter(), tick
            for f in frames:
                tel.camera(f.camera, f.rgb, f.depth, f.K, f.cam_pos, _rot_to_quat(f.cam_rot))

        def wait_llm() -> None:
            start = world.sim_time
            while world.sim_time < start + opt.llm_latency_s:
                step_world()
            rep.llm_wait_s += world.sim_time - start

        # look before planning: a few frames so perception knows the scene
        while world.sim_time < 0.35:
            step_world()
        if opt.fixed_plan is not None:
            result = PlanResult(True, None, "", [(a, list(args)) for a, args in opt.fixed_plan], [], "")
            rep.plans.append([step_label(s) for s in result.plan])
            tel.event("plan", "fixed: " + " ".join(rep.plans[-1]))
        else:
            scene = describe_scene(sc, perception, ctx, world.sim_time, self.stuck_drawers)
            if opt.llm_latency_s > 0:  # the first plan waits for the language model too (arms at rest)
                wait_llm()
            result = self._plan(scene)
        if not result.ok and result.category == "goal-already-true":
            tel.event("plan", "perception says the goal already holds; nothing to do")
            self._log("goal already holds; done")
            return
        if not result.ok:
            rep.failure = f"planning failed ({result.category}): {result.message}"
            return
        expected = self._expected_goal()
        if expected is not None and opt.fixed_plan is None:
            got = sorted(str(g) for g in self._goal)
            if got != expected:
                rep.failure = (
                    f"the interpreted goal {' '.join(got) or '(none)'} is not the scenario's expected goal "
                    f"{' '.join(expected)} (success: in {sc.path.name})"
                )
                tel.event("result", rep.failure, "ERROR")
                self._goal_rejected = True
                return
        rep.plan = list(rep.plans[-1])
        root = py_trees.composites.Sequence(
            "vlinbt", memory=True, children=[self._park_all(world.arm_names), self._compile(result)]
        )
        tree = ControlTree(root)
        self._tree = tree
        tree.setup(context=ctx)
        tel.attach(tree)
        collisions_seen: set[tuple] = set()
        overruns = 0
        seen_event = -1
        while True:
            interrupts.check()
            t_tick = time.perf_counter()
            step_world()
            if opt.escalate_on_move:
                events = perception.events_since(seen_event)
                if events:
                    seen_event = max(e.id for e in events)
                # only objects seen to move: appearing, going out of view, a drawer the robot opened itself,
                # the item in a hand or in a drawer moving with it are not changes a planner would be asked about
                held = {g.item for g in ctx.grips.values()}
                items = {o.name for o in sc.world.objects} - held
                moved = [
                    e
                    for e in events
                    if e.kind == "moved" and e.name in items and not _in_drawer(perception.estimate(e.name))
                ]
            try:
                tree.tick()
            except Exception as exc:  # a leaf's bug or bad parameter: the reason, not a traceback
                rep.failure = f"leaf-error: {_raising_behaviour(exc)} raised {type(exc).__name__}: {exc}"
                tel.event("result", rep.failure, "ERROR")
                self._log(rep.failure)
                return
            delay = motion.take_planning_time()
            if delay > 0:  # the arms wait while the motion planner plans
                for a in world.arm_names:
                    world.robots.hold(a)
                until = world.sim_time + delay
                while world.sim_time < until:
                    step_world()
            self._after_tick(world, perception, ctx, tick, t_tick, collisions_seen)
            if opt.progress is not None and tick % PROGRESS_EVERY == 0:
                tip = root.tip()
                opt.progress(world.sim_time, tip.name if tip is not None else "", len(rep.replans))
            status = root.status
            if status == Status.SUCCESS:
                # let the scene settle before the evaluator looks
                settle_until = world.sim_time + 0.5
                while world.sim_time < settle_until:
                    step_world()
                break
            if opt.escalate_on_move and moved and status == Status.RUNNING:
                ctx.fail(
                    FailureReason.TARGET_MOVED,
                    "perception saw a target move (VLA-only escalates every change)",
                    "executor",
                )
                status = Status.FAILURE
            if status == Status.FAILURE:
                f = ctx.failure
                reason = f.reason if f else FailureReason.UNKNOWN
                rep.replans.append(
                    {"reason": reason, "tick": tick, "text": f.text if f else "", "leaf": f.leaf if f else ""}
                )
                tel.event("replan", f"replan {len(rep.replans)}: {reason}: {f.text if f else ''}", "WARN")
                self._log(f"replan {len(rep.replans)} at tick {tick}: {reason}: {f.text if f else ''}")
                if opt.fixed_plan is not None:
                    rep.failure = (
                        f"fixed plan failed ({reason}: {f.text if f else ''}); no replanning without VLIN"
                    )
                    return
                if len(rep.replans) > limits["max_replans"]:
                    rep.failure = f"gave up after {limits['max_replans']} replans (last: {reason})"
                    return
                for a in world.arm_names:
                    world.robots.hold(a)
                if reason == "collision":
                    self._back_off(world, step_world)
                if reason == FailureReason.DRAWER_STUCK and f is not None and f.place is not None:
                    # learned fact for the interpreter: this drawer will not open, plan around it
                    self.stuck_drawers.add(f.place)
                if opt.llm_latency_s > 0:  # the arms wait for the language model, sim time runs on
                    wait_llm()
                ctx.failure = None
                result = self._plan(describe_scene(sc, perception, ctx, world.sim_time, self.stuck_drawers))
                if not result.ok and result.category == "goal-already-true":
                    tel.event("plan", "perception says the goal already holds; nothing left to do")
                    self._log("goal already holds; done")
                    break
                if not result.ok:
                    why = f"{reason}: {f.text}" if f is not None else reason
                    rep.failure = f"replanning failed ({result.category}) after {why}: {result.message}"
                    if self.stuck_drawers:  # say what was learned: usually why nothing plans any more
                        rep.failure += f" [learned: {', '.join(sorted(self.stuck_drawers))} stuck]"
                    return
                new = self._compile(result)
                old = root.children[-1]
                tree.replace_subtree(old.id, new)
                for node in new.iterate():
                    node.setup(context=ctx)
                tel.tree_changed(tree)
            if world.sim_time > limits["max_sim_time_s"]:
                rep.failure = f"time limit: {limits['max_sim_time_s']:.0f} s of sim time"
                return
            if opt.max_wall_s and time.perf_counter() - wall0 > opt.max_wall_s:
                rep.failure = f"wall-time limit: {opt.max_wall_s:.0f} s"
                return
            if opt.realtime:
                ahead = (world.sim_time - 0.0) - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -control_dt:
                    overruns += 1
            rep.ticks = tick
            rep.retargets = ctx.stats.retargets
        rep.ticks = tick
        rep.retargets = ctx.stats.retargets
        rep.retarget_log = ctx.stats.retarget_log
        rep.realtime_overruns = overruns
        if ctx.stats.policy_ms:
            rep.policy_ms_median = float(np.median(ctx.stats.policy_ms))

    def _back_off(self, world: World, step_world, lift_m: float = 0.05, ticks: int = 12) -> None:
        """After a collision, move each touching arm straight up a little so the next plan starts free."""
        r = world.robots
        arms = {c.arm for c in world.robots.collisions()}
        goals = {a: (r.state(a).ee_pos + np.array([0.0, 0.0, lift_m]), r.state(a).ee_quat) for a in arms}
        for _ in range(ticks):
            for a, (pos, quat) in goals.items():
                r.move_by(a, r.inverse_kinematics(a, pos, quat) - r.state(a).q)
            step_world()
        for a in arms:
            r.hold(a)

    def _after_tick(
        self, world: World, perception, ctx: RunContext, tick: int, t_tick: float, collisions_seen: set[tuple]
    ) -> None:
        """Per-tick bookkeeping after the tree ticked: collision accounting and telemetry."""
        rep, tel = self.report, self.telemetry
        for c in ctx.robots.collisions():  # contact sensing, through the robots' face
            key = (c.arm, c.link, c.other)
            if key not in collisions_seen:
                collisions_seen.add(key)
                rep.collisions += 1
                tel.event("collision", f"{c.arm} link {c.link} touched {c.other}", "WARN")
        if not tel.enabled:
            return
        trace = self._trace
        if trace is None or trace.telemetry is not tel:
            trace = self._trace = tel.tick_trace(
                world.arm_names, world.client, world.bodies, ctx.stats.policy_ms
            )
        sim_time = world.sim_time
        # Progress, 3D state, robots and objects every trace.sample_every ticks (5 Hz): the viewer
        # interpolates nothing, but a few frames a second read well. The trace keeps what this tick has
        # as it is (the arm states the leaves and the policy read, cached per physics step, read-only
        # arrays; each running Reach's goal, a tuple it replaces when it retargets) and derives every
        # series when telemetry sends.
        if tick % trace.sample_every == 0:
            if trace.policy_ms is not ctx.stats.policy_ms:  # a new run context: a trace of its calls
                trace = self._trace = tel.tick_trace(
                    world.arm_names, world.client, world.bodies, ctx.stats.policy_ms
                )
            robots = ctx.robots
            reaches = self._running_reaches()
            trace.sample(
                tick,
                sim_time,
                [robots.state(a) for a in world.arm_names],
                [(node.arm, node.goal) for node in reaches],
                ctx.stats.retargets,
                len(rep.replans),
                robots=True,  # robots drawn at every sample (5 Hz)
            )
            self._log_objects(world, perception, reaches, trace)
        # last, in line (not a call: this runs cold every tick): the tick's row, for tick_ms
        trace.rows.extend((tick, sim_time, time.perf_counter() - t_tick))

    def _log_objects(self, world: World, perception, reaches: list, trace) -> None:
        """Estimated poses (position, yaw) beside ground truth, which the trace reads when it is due, and
        each running Reach's goal (the executor may read ground truth for the recording; the leaves
        never do)."""
        tel = self.telemetry
        est = {}
        names = self._object_names
        for name in names:
            e = perception.pose(name)
            if e is not None:
                est[name] = e
        if self._truth_of[0] is not world:
            self._truth_of = (world, world.ground_truth().pose_tuple)
        trace.objects(est, self._truth_of[1], names)
        # A Reach replaces its goal tuple when it retargets: an unchanged one needs no new look.
        logged = self._goals_logged if self._goals_logged[0] is tel else (tel, {})
        self._goals_logged = logged
        for node in reaches:
            goal = node.goal
            if goal is not None and logged[1].get(node.arm) is not goal:
                logged[1][node.arm] = goal
                tel.target(node.arm, goal[0], goal[1])

    def _running_reaches(self) -> list:
        tree = self._tree
        if tree is None:
            return []
        # Reach nodes change only when a replan replaces part of the tree, and which of them run only
        # when the telemetry handler sees the tree's statuses change (plain attributes, no key tuple:
        # this runs cold at every sample)
        replans = len(self.report.replans)
        if tree is not self._reaches_of or replans != self._reaches_replans:
            self._reaches_of, self._reaches_replans = tree, replans
            self._reaches = [n for n in tree.root.iterate() if isinstance(n, Reach)]
            self._running_revision = None
        revision = self.telemetry.tree_revision
        if revision != self._running_revision:
            self._running_revision = revision
            self._running = [n for n in self._reaches if n.status is _RUNNING]
        return self._running

    @staticmethod
    def _park_all(arms: list[str]) -> py_trees.behaviour.Behaviour:
        """Prelude: every arm to its parking pose, out of the shared workspace and the overhead view."""
        from vlinbt.behaviours import Reach, TargetSpec

        return py_trees.composites.Parallel(
            "park arms",
            policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True),
            children=[
                Reach(f"park {a}", a, TargetSpec("park", True), tolerance=0.05, orient_tolerance=0.3)
                for a in arms
            ],
        )

    def _compile(self, result: PlanResult):
        return compile_plan(result.plan, self.bindings, self.domain, name=f"plan {len(self.report.plans)}")

    def compile_first_plan(self) -> py_trees.behaviour.Behaviour:
        """The tree of the first plan, planned from the scenario's initial layout (for --print-tree)."""
        from vlinbt.telemetry import Telemetry

        self.telemetry = Telemetry(enabled=False)
        result = self._plan(restrict_reach(self.sc.initial_scene(), self.sc))
        if not result.ok:
            raise VlinbtError(f"planning failed ({result.category}): {result.message}")
        return py_trees.composites.Sequence("vlinbt", memory=True, children=[self._compile(result)])


def _raising_behaviour(exc: BaseException) -> str:
    """The name of the innermost behaviour on the exception's stack (the leaf that raised)."""
    name = "?"
    tb = exc.__traceback__
    while tb is not None:
        me = tb.tb_frame.f_locals.get("self")
        if isinstance(me, py_trees.behaviour.Behaviour):
            name = me.name
        tb = tb.tb_next
    return name


def _in_drawer(est) -> bool:
    """Perceived inside a drawer (it moves when the drawer is pulled or pushed)."""
    return est is not None and est.inside in DRAWER_NAMES


def _rot_to_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrix -> quaternion xyzw."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        return np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s])
    i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
    q = np.zeros(4)
    q[i] = 0.25 * s
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    q[3] = (m[k, j] - m[j, k]) / s
    return q
