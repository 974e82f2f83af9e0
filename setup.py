"""The one part of the build pyproject.toml cannot declare stably: five hot loops, compiled (no
numpy headers): the planner's string pulling (planning/_prune.c), the camera coverage's cells in
view (behaviours/_coverage.c), the simulated lidar's cast through the walls
(mission/sim/_raycast.c), the localization's ray march (localization/_cast.c) and the free
space's Dijkstra search (planning/_dijkstra.c: the bench generator and the judge's legal route).
All are optional: where they cannot be built (no C compiler or Python's headers) the install goes
on and the Python modules beside them (string_pull.py, coverage.py, world.py, raycast.py,
freespace.py) run the same computations in numpy or Python, with the same results, only slower."""
import sys

from setuptools import Extension, setup

# no floating-point contraction: a fused multiply-add would round unlike numpy's separate steps
FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off"]

setup(ext_modules=[
    Extension("planning._prune", ["planning/_prune.c"], optional=True, extra_compile_args=FLAGS),
    Extension("behaviours._coverage", ["behaviours/_coverage.c"], optional=True, extra_compile_args=FLAGS),
    Extension("mission.sim._raycast", ["mission/sim/_raycast.c"], optional=True, extra_compile_args=FLAGS),
    Extension("localization._cast", ["localization/_cast.c"], optional=True, extra_compile_args=FLAGS),
    Extension("planning._dijkstra", ["planning/_dijkstra.c"], optional=True, extra_compile_args=FLAGS),
])
