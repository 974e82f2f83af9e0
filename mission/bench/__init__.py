"""Batch runs (`cone-mission bench`): random scenarios on a map, run in parallel, one table.

The generator (:func:`generate_scenario`, in ``mission.bench.generator``) works on the map's
free space only (``planning.freespace``: clearance, coarse grid, routes, masks):

- a coarse grid (about 0.1 m) of cells where the robot fits (clearance >= 0.22 m to any
  non-free cell); shortest paths on it by Dijkstra (8-connected, sqrt(2) diagonals),
  smoothed; the route is the shortest path from start to goal;
- start and goal far apart (goal among the cells farthest from the start along the way);
- corridor cross-sections along the route (free distance to both sides, perpendicular to a
  straight stretch of the route, stable over +-0.6 m): gates span them (0.9-2.5 m wide, cones
  near the walls), legal direction along the route; single cones and slaloms keep room on
  their required side; a reversed gate (a one-way door against the route) goes only where
  closing that cross-section leaves a detour, and the route is then the detour;
- static obstacles against a wall and moving obstacles crossing the route, never closing the
  only way; kidnaps to random free poses from which the goal stays legally reachable (checked
  on the graph of free regions cut by the gates, each gate a one-way edge:
  ``mission.bench.legality``).

:func:`run_bench` (``mission.bench.batch``) runs the scenarios in worker processes
(``mission.sim.run.run_scenario`` or an injected runner) and :func:`format_table`
(``mission.bench.table``) prints success rate, rule violations, collisions, kidnaps recovered,
mean time and time against the shortest possible (shortest route length / 0.26 m/s), and
failures by reason. Map frame, metres, radians, sim seconds.
"""

from mission.bench.batch import BenchResult, Runner, default_runner, failure_reason, run_bench, scenario_seed
from mission.bench.generator import MAX_SPEED, Generated, generate_scenario
from mission.bench.legality import legal_reachability
from mission.bench.table import format_table

__all__ = ["MAX_SPEED", "BenchResult", "Generated", "Runner", "default_runner", "failure_reason",
           "format_table", "generate_scenario", "legal_reachability", "run_bench", "scenario_seed"]
