"""The tables' presentation: the paper's figures to compare with, the markdown table and the bar chart."""

from __future__ import annotations

import math
import re
import statistics
from pathlib import Path
from typing import Any

from vlinbt.bench.methods import METHOD_MOTION, METHODS, MethodSettings

__all__ = ["PAPER", "PAPER_NAMES", "TABLE_OF", "llm_wait_s", "render_markdown", "plot_bars", "seed_text"]

TABLE_OF = {
    "find_mouse": "Table I (multi-step: find the hidden mouse)",
    "dynamic_pick_place": "Table II (dynamic)",
}

# Transcribed from the paper's text (seed/VLIN-RL.txt, section VI, Tables I and II; "over 10 runs").
# Only VLA-Only's time/success cells survive in the text; the other methods' sim and real time/success
# cells are missing there (None). The collision and position-error row is not labelled sim or real.
PAPER: dict[str, dict[str, dict[str, str | None]]] = {
    "find_mouse": {
        "vlin_rrt": {"sim": None, "real": None, "collision": "10.8%", "pos_error": "0.04±0.01"},
        "rl_only": {"sim": None, "real": None, "collision": "7.6%", "pos_error": "0.02±0.01"},
        "vla_only": {
            "sim": "13.8±0.3 s / 85.3%",
            "real": "16.7±0.3 s / 74.8%",
            "collision": "18.3%",
            "pos_error": "0.06±0.01",
        },
        "vlinbt": {"sim": None, "real": None, "collision": "2.3%", "pos_error": "0.01±0.01"},
    },
    "dynamic_pick_place": {
        "vlin_rrt": {"sim": None, "real": None, "collision": "3.6%", "pos_error": "0.04±0.01"},
        "rl_only": {"sim": None, "real": None, "collision": "2.1%", "pos_error": "0.02±0.01"},
        "vla_only": {
            "sim": "12.7±1.5 s / 82.5%",
            "real": "14.9±1.8 s / 68.8%",
            "collision": "8.3%",
            "pos_error": "0.06±0.01",
        },
        "vlinbt": {"sim": None, "real": None, "collision": "1.1%", "pos_error": "0.01±0.01"},
    },
}
PAPER_NAMES = {
    "vlin_rrt": "VLIN-RRT",
    "rl_only": "RL-Only",
    "vla_only": "VLA-Only",
    "vlinbt": "Ours (vlinbt)",
}


def llm_wait_s(rec: dict[str, Any]) -> float:
    """Sim time a run spent waiting for the modelled language model. Records written before the executor
    reported it (``llm_wait_s``) give the modelled wait times their VLIN calls (within a control tick)."""
    if "llm_wait_s" in rec:
        return float(rec["llm_wait_s"])
    return float(rec.get("llm_latency_s") or 0.0) * len(rec.get("planning_ms") or [])


def _collisions(e: dict) -> str:
    """The collision cell: runs with a collision, and of those with two arms pressed together."""
    cell = f"{e['collision_rate'] * 100:.0f}%"
    pressed = e.get("arm_press_rate") or 0.0
    return cell + (f" ({pressed * 100:.0f}% arms pressed)" if pressed else "")


def _pm(mean: float | None, std: float | None, digits: int) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(map(str, seeds)) or "none"


def render_markdown(result: dict[str, Any], meta: dict[str, Any], png_name: str | None = None) -> str:
    """Our tables beside the paper's simulation figures, as markdown."""
    s: MethodSettings = meta["settings"]
    ray = meta.get("ray")
    where = (
        f"{meta['workers']} worker processes"
        if ray is None
        else f"Ray tasks ({'a local Ray of ' + str(meta['workers']) + ' CPUs' if ray == 'local' else 'cluster ' + ray})"
    )
    lines = [
        "# Tables I and II in simulation",
        "",
        f"Generated {meta['date']} by `vlinbt.bench tables`: {meta['runs']} runs per method and scenario "
        f"(seeds {seed_text(meta['seeds'])}, the same for every method), {where}, "
        f"{meta['elapsed_s'] / 60:.1f} min wall in all" + (f"; {meta['cut']}." if meta.get("cut") else "."),
    ]
    if meta.get("reused"):
        lines[-1] += (
            f" {meta['reused']} of the runs were reused from earlier runs "
            f"(`--reuse {meta['reused_from']}`; their wall times add up to {meta['reused_wall_s'] / 60:.1f} min, "
            f"about {meta['reused_wall_s'] / 60 / max(meta['workers'], 1):.1f} min on {meta['workers']} workers)."
        )
    if meta.get("command"):
        lines += ["", "```", meta["command"], "```"]
    latency_for = ", ".join(sorted(s.llm_latency_for)) or "none"
    lines += [
        "",
        f"Interpreter: `{s.llm}`. Modelled language-model wait: {s.llm_latency_s:.1f} s of sim time per VLIN "
        f"call (the first plan and each replan), for {latency_for} (a model, not a measurement: see `vlinbt/bench/methods.py`).",
        "Each run stops at its scenario's sim-time limit"
        + (f", lowered to {meta['max_sim_s']:.0f} s here" if meta.get("max_sim_s") else "")
        + (f", or after {s.max_wall_s:.0f} s of wall time" if s.max_wall_s else "")
        + " (a failure). "
        "Time is sim time of the successful runs (mean ± sample std); wall is the run's wall time "
        "(all runs, on this machine). Collision: runs with at least one arm contact outside grasping. "
        "Position error: final distance, in the desk plane, from the item to its place (successful runs).",
    ]
    for sc, methods in result.items():
        lines += ["", f"## {TABLE_OF.get(sc, sc)}: `{sc}`", ""]
        lines += [
            "| method | motion | success | time (s) | of which LM wait (s) | wall (s) | collision | pos. error (m) | replans | "
            "retargets | errors | paper sim time / success | paper collision | paper pos. error (m) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for m, e in methods.items():
            paper = PAPER.get(sc, {}).get(m, {})
            wait = "–" if e.get("llm_wait_mean_s") is None else f"{e['llm_wait_mean_s']:.1f}"
            lines.append(
                f"| {PAPER_NAMES.get(m, m)} | {e['motion']} | {e['success_rate'] * 100:.0f}% | "
                f"{_pm(e['time_mean_s'], e['time_std_s'], 1)} | {wait} | "
                f"{_pm(e['wall_time_mean_s'], e['wall_time_std_s'], 1)} | {_collisions(e)} | "
                f"{_pm(e['pos_error_mean_m'], e['pos_error_std_m'], 3)} | {e['replans_mean']:.1f} | "
                f"{e['retargets_mean']:.1f} | {e['errors']} | {paper.get('sim') or 'missing'} | "
                f"{paper.get('collision') or 'missing'} | {paper.get('pos_error') or 'missing'} |"
            )
        fails: dict[str, int] = {}
        for m, e in methods.items():
            for r in e["per_run"]:
                if not r["success"]:
                    why = re.split(r"[:(]", r.get("error") or r.get("failure") or "unknown")[0].strip()
                    fails[f"{m}: {why}"] = fails.get(f"{m}: {why}", 0) + 1
        if fails:
            lines += ["", "Failures: " + "; ".join(f"{k} ×{v}" for k, v in sorted(fails.items())) + "."]
    lines += [
        "",
        "## The paper's cells",
        "",
        "Transcribed from the paper's text (section VI; its tables say \"over 10 runs\"). Only VLA-Only's "
        "time/success cells survive there (sim 13.8±0.3 s / 85.3% multi-step, 12.7±1.5 s / 82.5% dynamic; "
        "real 16.7±0.3 s / 74.8% and 14.9±1.8 s / 68.8%). The sim and real time/success cells of VLIN-RRT, "
        "RL-Only and Ours are missing in both tables. The collision and position-error row (Ours 2.3% and "
        "1.1%) is not labelled sim or real. The paper used two AUBO i5 arms and DeepSeek-R1; this bench uses "
        "two Pandas, the rule-based interpreter and a modelled LLM wait, so the figures compare in kind, not "
        "in value.",
        "",
        "Methods (`vlinbt/bench/methods.py`): "
        + "; ".join(f"{PAPER_NAMES[m]} = `{m}` (motion {METHOD_MOTION[m]})" for m in METHODS)
        + ".",
        "",
        "Regenerate with the command above (the defaults run both scenarios and all four methods).",
        "",
        "## Known limits of the baselines here",
        "",
        "- VLIN-RRT's collision world (`vlinbt/policy/collision_checks.py`) holds the arms and the desk plane only, not "
        "the cabinet: its joint-space paths into an open drawer clip the cabinet and the open-loop arm "
        "stalls there until the reach times out: a limit of this implementation, not of RRT-Connect.",
        "- VLA-Only escalates every object perception sees move, except the item in a hand or in a drawer "
        "(they move because the robot carries them or pulls the drawer); objects appearing or going out of "
        "view are not escalated. On the dynamic scenario the target moves again while the replan waits for "
        "the language model, so its runs end in repeated target-moved replans or in motion timeouts of its "
        "open-loop waypoints.",
        "- RL-Only runs the same RL leaves and guards as vlinbt on a hand-written plan (on the dynamic "
        "scenario the plan vlinbt finds: pick with the right arm, put in the box). What separates the two "
        "where both succeed is vlinbt's VLIN calls, the modelled language-model wait: RL-Only is the lower "
        "bound of any method that interprets the instruction." + _twin_note(result),
    ]
    if png_name:
        lines += ["", f"![success, collisions and time per method]({png_name})"]
    return "\n".join(lines) + "\n"


def _twin_note(result: dict[str, Any]) -> str:
    """vlinbt's time less its language-model wait against RL-Only's, seed by seed, per scenario."""
    out = []
    for sc, methods in result.items():
        if "vlinbt" not in methods or "rl_only" not in methods:
            continue
        ok = [
            {r["seed"]: r for r in methods[m]["per_run"] if r["success"] and r.get("error") is None}
            for m in ("vlinbt", "rl_only")
        ]
        seeds = sorted(set(ok[0]) & set(ok[1]))
        if not seeds:
            continue
        d = [ok[0][k]["sim_time_s"] - llm_wait_s(ok[0][k]) - ok[1][k]["sim_time_s"] for k in seeds]
        out.append(
            f"`{sc}`, the {len(seeds)} seeds both solve: vlinbt's time less its wait is RL-Only's "
            f"{statistics.fmean(d):+.2f} s on average ({min(d):+.2f} to {max(d):+.2f} s)"
        )
    return (" Measured here: " + "; ".join(out) + ".") if out else ""


def plot_bars(result: dict[str, Any], path: Path) -> None:
    """Success and collision rates, and sim time (mean ± std), per method and scenario, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    scenarios = list(result)
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(10, 3.2 * len(scenarios)), squeeze=False)
    for row, sc in enumerate(scenarios):
        methods = list(result[sc])
        x = np.arange(len(methods))
        labels = [PAPER_NAMES.get(m, m) for m in methods]
        e = [result[sc][m] for m in methods]
        ax = axes[row][0]
        ax.bar(x - 0.2, [v["success_rate"] * 100 for v in e], 0.4, label="success")
        ax.bar(x + 0.2, [v["collision_rate"] * 100 for v in e], 0.4, label="collision")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_ylabel("% of runs")
        ax.set_title(f"{sc}: rates")
        ax.legend(fontsize=8)
        ax = axes[row][1]
        means = [v["time_mean_s"] or 0.0 for v in e]
        stds = [v["time_std_s"] or 0.0 for v in e]
        ax.bar(x, means, 0.5, yerr=stds, capsize=4, color="tab:green")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylabel("sim time of successful runs (s)")
        ax.set_title(f"{sc}: time")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
