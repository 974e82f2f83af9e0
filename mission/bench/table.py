"""The bench table for people: success rate, rule violations, collisions, kidnaps recovered,
times against the shortest possible, failures by reason."""
from __future__ import annotations

from pathlib import Path

from mission.bench.batch import TAXONOMY_FEATURES, BenchResult
from mission.bench.generator import MAX_SPEED, MIX_VERSION


def format_table(result: BenchResult) -> str:
    """The bench table for people."""
    a = result.aggregate()
    n = a["scenarios"]

    def pct(k: int) -> str:
        return f"{100.0 * k / n:.1f} %" if n else "-"

    lines = [
        f"cone-mission bench: {n} scenarios on {Path(a['map']).name}, seed {a['seed']}, "
        f"{a['jobs']} jobs, {a['wall_time_s']:.1f} s wall, scenario mix {MIX_VERSION}"
        + (f", config {Path(a['config']).name}" if a.get("config") else ""),
        f"  {'success':<28}{a['successes']}/{n}  ({pct(a['successes'])}; 95 % Wilson lower bound "
        f"{100.0 * a['success_wilson_lower_95']:.1f} %)",
        f"  {'rule violations':<28}{a['cone_violations']}  (in {a['runs_with_violations']} runs)",
        f"  {'collisions':<28}{a['collisions']}  (in {a['runs_with_collisions']} runs)",
        f"  {'kidnaps recovered':<28}{a['kidnaps_recovered']}/{a['kidnaps']}",
    ]
    if a["mean_sim_time_s"] is not None:
        lines.append(f"  {'mean sim time (successes)':<28}{a['mean_sim_time_s']:.1f} s")
        if a["mean_time_ratio"] is not None:
            lines.append(f"  {'time / shortest legal':<28}{a['mean_time_ratio']:.2f}x mean, "
                         f"{a['median_time_ratio']:.2f}x median over {a['time_ratio_runs']} kidnap-free "
                         f"successes  (shortest = legal route length / {MAX_SPEED} m/s)")
    else:
        lines.append(f"  {'mean sim time (successes)':<28}-")
    if a["failures_by_reason"]:
        lines.append("  failures by reason:")
        for reason, count in a["failures_by_reason"].items():
            lines.append(f"    {reason:<30} {count}")
        lines += _taxonomy_lines(a["failure_taxonomy"])
    else:
        lines.append("  failures by reason:        none")
    return "\n".join(lines)


def _taxonomy_lines(tax: dict) -> list[str]:
    """Failures by reason x feature (a run counts under each feature of its scenario)."""
    features = [f for f in TAXONOMY_FEATURES if any(f in row for row in tax.values())]
    if not features:
        return []
    short = {"moving_obstacle": "moving", "single_cone": "single", "slalom": "slalom",
             "reversed_gate": "reversed", "kidnap_sensed": "kid.sensed", "kidnap_silent": "kid.silent",
             "none": "none"}
    lines = ["  failures by reason x feature (a run counts under each of its features):",
             "    " + f"{'':<30}" + "".join(f"{short[f]:>11}" for f in features)]
    for reason, row in tax.items():
        lines.append("    " + f"{reason:<30}" + "".join(f"{row.get(f, 0):>11}" for f in features))
    return lines
