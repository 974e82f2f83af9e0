"""The bench table for people: success rate, rule violations, collisions, kidnaps recovered,
times against the shortest possible, failures by reason."""
from __future__ import annotations

from pathlib import Path

from mission.bench.batch import BenchResult
from mission.bench.generator import MAX_SPEED


def format_table(result: BenchResult) -> str:
    """The bench table for people."""
    a = result.aggregate()
    n = a["scenarios"]

    def pct(k: int) -> str:
        return f"{100.0 * k / n:.1f} %" if n else "-"

    lines = [
        f"cone-mission bench: {n} scenarios on {Path(a['map']).name}, seed {a['seed']}, "
        f"{a['jobs']} jobs, {a['wall_time_s']:.1f} s wall"
        + (f", config {Path(a['config']).name}" if a.get("config") else ""),
        f"  {'success':<28}{a['successes']}/{n}  ({pct(a['successes'])})",
        f"  {'rule violations':<28}{a['cone_violations']}  (in {a['runs_with_violations']} runs)",
        f"  {'collisions':<28}{a['collisions']}  (in {a['runs_with_collisions']} runs)",
        f"  {'kidnaps recovered':<28}{a['kidnaps_recovered']}/{a['kidnaps']}",
    ]
    if a["mean_sim_time_s"] is not None:
        lines.append(f"  {'mean sim time (successes)':<28}{a['mean_sim_time_s']:.1f} s")
        lines.append(f"  {'time / shortest possible':<28}{a['mean_time_ratio']:.2f}x mean, "
                     f"{a['median_time_ratio']:.2f}x median  (shortest = route length / {MAX_SPEED} m/s)")
    else:
        lines.append(f"  {'mean sim time (successes)':<28}-")
    if a["failures_by_reason"]:
        lines.append("  failures by reason:")
        for reason, count in a["failures_by_reason"].items():
            lines.append(f"    {reason:<26}{count}")
    else:
        lines.append("  failures by reason:        none")
    return "\n".join(lines)
