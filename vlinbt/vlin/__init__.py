"""Vision-Language Interpreter: instruction + scene description -> PDDL problem -> Fast Downward plan.

The executor's entry points:

- ``plan_instruction(instruction, scene, domain_path, interpreter, max_rounds=3) -> PlanResult``
- ``check_and_plan(domain_text, problem_text) -> CheckResult``
- ``make_interpreter("rule" | "openai", **kwargs) -> Interpreter``
- ``VlinPlanner(interpreter, domain_path, max_rounds)``: the same behind the ``vlinbt.ports.TaskPlanner`` port
"""

from vlinbt.vlin.checks import CATEGORIES
from vlinbt.vlin.downward import FastDownward
from vlinbt.vlin.interpreter import INTERPRETERS, InstructionError, Interpreter, Round, make_interpreter
from vlinbt.vlin.llm import OpenAIInterpreter
from vlinbt.vlin.loop import CheckResult, PlanResult, check_and_plan, load_domain, plan_instruction
from vlinbt.vlin.planner import VlinPlanner
from vlinbt.vlin.rule_based import RuleInterpreter, ground_goal
from vlinbt.vlin.scene import SceneDescription, SceneObject

__all__ = [
    "CATEGORIES",
    "CheckResult",
    "FastDownward",
    "INTERPRETERS",
    "InstructionError",
    "Interpreter",
    "OpenAIInterpreter",
    "PlanResult",
    "Round",
    "RuleInterpreter",
    "SceneDescription",
    "SceneObject",
    "VlinPlanner",
    "check_and_plan",
    "ground_goal",
    "load_domain",
    "make_interpreter",
    "plan_instruction",
]
