"""cone-mission's top floor: runner, run folder, judge, scenario, bench, the backends
(``mission/sim/``, ``mission/ros/``) and the CLI. Nothing below it imports it."""
