"""Benchmarks: ``python -m vlinbt.bench SUBCOMMAND --json PATH``.

Each subcommand is a module of this package exposing ``add_arguments(parser)`` and ``run(args) -> dict``;
the dict is printed and written as JSON (``vlinbt.cli.emit_json``).
"""

__all__ = ["SUBCOMMANDS"]

# subcommand -> the module that measures it (vlinbt.bench.<module>)
SUBCOMMANDS = {
    "plan": "planning_latency",
    "perception": "perception",
    "policy": "policy",
    "policy-env": "policy_env",
    "ticks": "ticks",
    "retarget": "retarget",
    "tables": "tables",
    "faults": "fault_runs",
    "collection": "collection",
    "telemetry": "telemetry",
    "run-speed": "run_speed",
    "partial-order": "partial_order",
    "all": "all",
}
