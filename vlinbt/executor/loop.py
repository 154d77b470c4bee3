"""The executor: one control loop that owns sim time, built from injected parts.

The parts (``vlinbt.ports``): a task planner (VLIN by default), a motion planner (``vlinbt.motion``), an
escalation policy (by default only a failed subtask escalates) and tick observers (the recording, and
any of the caller's). Each control tick: step physics -> perception update when a frame is due ->
observers' ``on_step`` -> ``tree.tick()`` (guards first, then the running leaves) -> the arms wait out the
motion planner's planning time -> collision accounting -> observers' ``on_tick``. Root FAILURE (or the
escalation policy's word) escalates: the task planner replans from the perceived state plus what was
learned, and the plan's subtree is replaced between ticks (bounded replans). Root SUCCESS ends the run;
every atom of the planned goal, checked on ground truth (``vlinbt.goal_evaluator``), decides success.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import py_trees
from py_trees.common import Status

from vlinbt import interrupts
from vlinbt.behaviours.context import RunContext
from vlinbt.behaviours.registry import import_module_leaves
from vlinbt.config_files import read_text_file
from vlinbt.errors import ConfigError, ResourceError, VlinbtError
from vlinbt.executor.arm_moves import back_off, keep_clear_while_waiting, park_all, park_poses
from vlinbt.executor.collisions import count_collisions
from vlinbt.executor.escalation import EscalateOnFailure
from vlinbt.executor.options import RunOptions
from vlinbt.executor.outcome import evaluate_run, expected_goal, raising_behaviour, result_summary
from vlinbt.executor.report import RunReport
from vlinbt.executor.scene import describe_scene
from vlinbt.goal_evaluator import goal_atoms, literals
from vlinbt.motion import check_motion_planner, make_motion_planner
from vlinbt.ports import (
    Escalation,
    Failure,
    FailureReason,
    MotionPlanner,
    PerceptionPipeline,
    TaskPlanner,
    TickObserver,
)
from vlinbt.scenario import Scenario, allowed_roots, restrict_reach
from vlinbt.sim.world import World
from vlinbt.tree_builder import ControlTree, SharedSpaces, compile_plan, load_bindings
from vlinbt.tree_builder.builder import step_label
from vlinbt.vlin.interpreter import make_interpreter
from vlinbt.vlin.loop import PlanResult
from vlinbt.vlin.pddl_reader import PddlSyntaxError, read_domain
from vlinbt.vlin.planner import VlinPlanner

__all__ = ["Executor", "PROGRESS_EVERY", "LOOK_UNTIL_S", "SETTLE_S"]

PROGRESS_EVERY = 15  # ticks between progress calls (0.5 s of sim time at 30 Hz)
LOOK_UNTIL_S = 0.35  # perception looks until this sim time (the world has settled already) before planning
SETTLE_S = 0.5  # sim seconds the scene settles after the tree succeeds, before the evaluator looks
_SUCCESS, _FAILURE, _RUNNING = Status.SUCCESS, Status.FAILURE, Status.RUNNING


class Executor:
    """Runs one scenario for one seed. ``run()`` always returns a report (and writes it and the recording
    when asked), also when the task fails or is interrupted."""

    def __init__(self, scenario: Scenario, options: RunOptions):
        self.sc = scenario
        self.opt = options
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
        vlin = VlinPlanner(
            make_interpreter(options.llm, **options.llm_options),
            scenario.domain_path,
            scenario.limits["max_rounds"],
            name=options.llm,
        )
        self.task_planner: TaskPlanner = (
            options.task_planner(scenario, vlin) if options.task_planner else vlin
        )
        self.escalation: Escalation = (
            options.escalation(scenario) if options.escalation else EscalateOnFailure()
        )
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
        self._tick = 0
        self._observers: list[TickObserver] = list(options.observers)

    # ------------------------------------------------------------------ planning
    def _plan(self, scene) -> PlanResult:
        t = time.perf_counter()
        result = self.task_planner.plan(self.instruction, scene)
        self.report.planning_ms.append((time.perf_counter() - t) * 1000.0)
        self.report.rounds.extend(r.to_dict() for r in result.rounds)
        for r in result.rounds:
            self.telemetry.event(
                "interpreter",
                f"round {r.index}: {'ok' if r.ok else r.category} {r.message}".strip(),
                "INFO" if r.ok else "WARN",
            )
        if result.ok or result.category == "goal-already-true":
            # what the evaluator checks at the end: the planned goal; a plan with no problem (a fixed
            # action sequence) is checked against the scenario's expected goal
            self._goal = goal_atoms(result.problem) if result.problem else literals(self._expected() or [])
        if result.ok:
            steps = [step_label(s) for s in result.plan]
            self.report.plans.append(steps)
            self.report.final_plan = steps
            if result.problem:
                self.telemetry.document("pddl/problem", result.problem)
            self.telemetry.document("pddl/plan", "\n".join(steps))
            self.telemetry.event("plan", " ".join(steps))
            self._log("plan: " + " ".join(steps))
        return result

    def _expected(self) -> list[str] | None:
        return expected_goal(self.sc, own_instruction=self.opt.instruction is not None)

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
            if opt.perception is not None:
                perception = opt.perception(world.cameras, sc)
            else:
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
        opt, rep = self.opt, self.report
        rep.wall_time_s = time.perf_counter() - wall0
        try:
            if world is not None:
                evaluate_run(rep, world, self._goal, self.sc, self._goal_rejected)
        finally:
            self.telemetry.event("result", result_summary(rep), "INFO" if rep.success else "WARN")
            self.telemetry.close()
            if self.telemetry.close_error is not None:
                rep.recording_error = self.telemetry.close_error
            if world is not None:
                world.close()
            if opt.report:
                try:
                    rep.write(opt.report)
                    self.report_written = True
                except OSError as exc:
                    self.report_error = f"cannot write the report {opt.report}: {exc.strerror or exc}"

    # ------------------------------------------------------------------ the loop
    def _start(self, world: World, perception: PerceptionPipeline, motion: MotionPlanner) -> RunContext:
        """The leaves' context, the recording (which draws the robots now) and the stepping parameters."""
        rates = self.sc.rates
        self._substeps = max(1, rates["physics_hz"] // rates["control_hz"])
        ctx = RunContext(
            robots=world.robots,
            perception=perception,
            motion=motion,
            clock=lambda: world.sim_time,
            tick=lambda: self._tick,
            control_dt=self._substeps / rates["physics_hz"],
            limits=dict(self.sc.limits),
            events=self.telemetry.event,
            park_poses=park_poses(self.sc.world.arms),
        )
        self.ctx = ctx
        if self.telemetry.enabled:
            from vlinbt.executor.recording import RunRecording

            recording = RunRecording(
                self.telemetry,
                world,
                perception,
                ctx,
                [o.name for o in self.sc.world.objects],
                lambda: (ctx.stats.retargets, len(self.report.replans)),
            )
            self._observers.insert(0, recording)
        return ctx

    def _step(self, world: World, perception: PerceptionPipeline) -> None:
        """One control step of physics, then perception and the observers."""
        world.step(self._substeps)
        self._tick += 1
        frames = perception.update(world.sim_time)
        if frames:
            self.ctx.stats.last_frame_wall_s, self.ctx.stats.last_frame_tick = time.perf_counter(), self._tick
        for obs in self._observers:
            obs.on_step(self._tick, world.sim_time, frames)

    def _run_until(self, world: World, perception: PerceptionPipeline, sim_time: float) -> None:
        """Step (whole control steps) until ``sim_time``, the arms keeping their commands."""
        while world.sim_time < sim_time:
            self._step(world, perception)

    def _wait(self, world: World, perception: PerceptionPipeline, seconds: float) -> None:
        """Let sim time run on for ``seconds``, the arms keeping their commands."""
        self._run_until(world, perception, world.sim_time + seconds)

    def _wait_for_planner(self, world: World, perception: PerceptionPipeline) -> None:
        """The arms hold still while the task planner's modelled latency passes (sim time runs on)."""
        latency = self.task_planner.latency_s
        if latency > 0:
            start = world.sim_time
            self._wait(world, perception, latency)
            self.report.llm_wait_s += world.sim_time - start

    def _first_plan(self, world: World, perception: PerceptionPipeline) -> PlanResult | None:
        """Plan from what perception sees; None (with the report's failure set) when there is nothing to run."""
        rep, tel = self.report, self.telemetry
        scene = describe_scene(self.sc, perception, self.ctx, world.sim_time, self.stuck_drawers)
        self._wait_for_planner(world, perception)
        result = self._plan(scene)
        if not result.ok and result.category == "goal-already-true":
            tel.event("plan", "perception says the goal already holds; nothing to do")
            self._log("goal already holds; done")
            return None
        if not result.ok:
            rep.failure = f"planning failed ({result.category}): {result.message}"
            return None
        expected = self._expected()
        if expected is not None and result.problem:
            got = sorted(str(g) for g in self._goal)
            if got != expected:
                rep.failure = (
                    f"the interpreted goal {' '.join(got) or '(none)'} is not the scenario's expected goal "
                    f"{' '.join(expected)} (success: in {self.sc.path.name})"
                )
                tel.event("result", rep.failure, "ERROR")
                self._goal_rejected = True
                return None
        rep.plan = list(rep.plans[-1])
        return result

    def _run_loop(
        self, world: World, perception: PerceptionPipeline, motion: MotionPlanner, wall0: float
    ) -> None:
        opt, rep = self.opt, self.report
        limits = self.sc.limits
        ctx = self._start(world, perception, motion)
        self._run_until(world, perception, LOOK_UNTIL_S)  # a few frames, so perception knows the scene
        result = self._first_plan(world, perception)
        if result is None:
            return
        root = py_trees.composites.Sequence(
            "vlinbt", memory=True, children=[park_all(world.arm_names), self._compile(result)]
        )
        tree = ControlTree(root)
        tree.setup(context=ctx)
        for obs in self._observers:
            obs.on_tree(tree)
        collisions_seen: set[tuple] = set()
        truth = world.ground_truth()  # for the report's count of arms pressed together only
        overruns = 0
        control_dt = ctx.control_dt
        while True:
            interrupts.check()
            t_tick = time.perf_counter()
            self._step(world, perception)
            escalate = self.escalation.watch(ctx)
            try:
                tree.tick()
            except Exception as exc:  # a leaf's bug or bad parameter: the reason, not a traceback
                rep.failure = f"leaf-error: {raising_behaviour(exc)} raised {type(exc).__name__}: {exc}"
                self.telemetry.event("result", rep.failure, "ERROR")
                self._log(rep.failure)
                return
            delay = motion.take_planning_time()
            if delay > 0:  # the arms wait while the motion planner plans
                for a in world.arm_names:
                    world.robots.hold(a)
                self._wait(world, perception, delay)
            count_collisions(self.report, self.telemetry, ctx.robots, truth, collisions_seen)
            for obs in self._observers:
                obs.on_tick(self._tick, t_tick)
            if opt.progress is not None and self._tick % PROGRESS_EVERY == 0:
                tip = root.tip()
                opt.progress(world.sim_time, tip.name if tip is not None else "", len(rep.replans))
            status = root.status
            if status == _SUCCESS:
                self._wait(world, perception, SETTLE_S)  # let the scene settle before the evaluator looks
                break
            if escalate is not None and status == _RUNNING:
                ctx.failure = escalate
                ctx.events("failure", f"{escalate.leaf}: {escalate.text}", "WARN")
                status = _FAILURE
            if status == _FAILURE:
                done = self._escalate(world, perception, tree, ctx)
                if done is not None:
                    if done:  # the goal already holds
                        break
                    return
            if world.sim_time > limits["max_sim_time_s"]:
                rep.failure = f"time limit: {limits['max_sim_time_s']:.0f} s of sim time"
                return
            if opt.max_wall_s and time.perf_counter() - wall0 > opt.max_wall_s:
                rep.failure = f"wall-time limit: {opt.max_wall_s:.0f} s"
                return
            if opt.realtime:
                ahead = world.sim_time - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -control_dt:
                    overruns += 1
            rep.ticks = self._tick
            rep.retargets = ctx.stats.retargets
        rep.ticks = self._tick
        rep.retargets = ctx.stats.retargets
        rep.retarget_log = ctx.stats.retarget_log
        rep.realtime_overruns = overruns
        if ctx.stats.policy_ms:
            rep.policy_ms_median = float(np.median(ctx.stats.policy_ms))

    def _escalate(
        self, world: World, perception: PerceptionPipeline, tree: ControlTree, ctx: RunContext
    ) -> bool | None:
        """The tree failed: replan and swap the plan's subtree. None: go on; True: the goal already holds (stop,
        evaluate); False: the run ends here (the report's failure says why)."""
        rep, tel = self.report, self.telemetry
        f = ctx.failure or Failure(FailureReason.UNKNOWN, "", "", self._tick)
        reason = f.reason
        rep.replans.append({"reason": reason, "tick": self._tick, "text": f.text, "leaf": f.leaf})
        tel.event("replan", f"replan {len(rep.replans)}: {reason}: {f.text}", "WARN")
        self._log(f"replan {len(rep.replans)} at tick {self._tick}: {reason}: {f.text}")
        if not self.task_planner.replans:
            rep.failure = (
                f"plan failed ({reason}: {f.text}); task planner {self.task_planner.name!r} does not replan"
            )
            return False
        if len(rep.replans) > self.sc.limits["max_replans"]:
            rep.failure = f"gave up after {self.sc.limits['max_replans']} replans (last: {reason})"
            return False
        for a in world.arm_names:
            world.robots.hold(a)
        if reason == FailureReason.COLLISION:
            back_off(world.robots, lambda: self._step(world, perception))
        if reason == FailureReason.DRAWER_STUCK and f.place is not None:
            self.stuck_drawers.add(f.place)  # learned: this drawer will not open, plan around it
        self._wait_for_planner(world, perception)
        ctx.failure = None
        result = self._plan(describe_scene(self.sc, perception, ctx, world.sim_time, self.stuck_drawers))
        if not result.ok and result.category == "goal-already-true":
            tel.event("plan", "perception says the goal already holds; nothing left to do")
            self._log("goal already holds; done")
            return True
        if not result.ok:
            why = f"{reason}: {f.text}" if f.text else reason
            rep.failure = f"replanning failed ({result.category}) after {why}: {result.message}"
            if self.stuck_drawers:  # say what was learned: usually why nothing plans any more
                rep.failure += f" [learned: {', '.join(sorted(self.stuck_drawers))} stuck]"
            return False
        new = self._compile(result)
        root = tree.root
        tree.replace_subtree(root.children[-1].id, new)
        for node in new.iterate():
            node.setup(context=ctx)
        for obs in self._observers:
            obs.on_tree(tree)
        return None

    def _compile(self, result: PlanResult) -> py_trees.behaviour.Behaviour:
        name = f"plan {len(self.report.plans)}"
        # two hands in one drawer or in neighbouring ones of a cabinet would cross: the plan's order decides
        shared = SharedSpaces.rows(c.drawers for c in self.sc.world.furniture.cabinets)
        tree = compile_plan(result.plan, self.bindings, self.domain, name, shared, self.opt.order)
        return keep_clear_while_waiting(tree)

    def compile_first_plan(self) -> py_trees.behaviour.Behaviour:
        """The tree of the first plan, planned from the scenario's initial layout (for --print-tree)."""
        from vlinbt.telemetry import Telemetry

        self.telemetry = Telemetry(enabled=False)
        result = self._plan(restrict_reach(self.sc.initial_scene(), self.sc))
        if not result.ok:
            raise VlinbtError(f"planning failed ({result.category}): {result.message}")
        return py_trees.composites.Sequence("vlinbt", memory=True, children=[self._compile(result)])
