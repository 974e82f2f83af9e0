"""The one part of the build pyproject.toml cannot declare stably: the planner's string pulling,
compiled (planning/_prune.c, no numpy headers). It is optional: where it cannot be built (no C
compiler or Python's headers) the install goes on and planning/string_pull.py runs the same
search in numpy, which keeps the same points, only slower."""
import sys

from setuptools import Extension, setup

# no floating-point contraction: a fused multiply-add would round unlike numpy's separate steps
FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off"]

setup(ext_modules=[Extension("planning._prune", ["planning/_prune.c"], optional=True, extra_compile_args=FLAGS)])
