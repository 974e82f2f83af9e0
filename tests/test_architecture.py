"""House rules that code review would otherwise have to catch: ROS stays in its adapter,
decision code never reads the wall clock, and every package imports without ROS."""
from __future__ import annotations

import ast
import importlib
import pkgutil
import re
import textwrap

import pytest

from tests.conftest import ROOT

CORE = ["behaviours", "trees", "perception", "localization", "planning", "mission"]
ROS_IMPORT = re.compile(r"^\s*(import rclpy|from rclpy|import (rosgraph|geometry|sensor|nav|std|visualization|"
                        r"action)_msgs|from (rosgraph|geometry|sensor|nav|std|visualization|action|nav2|"
                        r"irobot_create|tf2)_msgs)", re.M)
WALL_CLOCK = re.compile(r"\btime\.(time|monotonic|sleep)\(|datetime\.now\(")


def python_files(package):
    for path in (ROOT / package).rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("mission/ros/"):
            continue
        yield rel, path.read_text()


@pytest.mark.parametrize("package", CORE)
def test_no_ros_imports_outside_the_adapter(package):
    offenders = [rel for rel, text in python_files(package) if ROS_IMPORT.search(text)]
    assert offenders == []


@pytest.mark.parametrize("package", ["behaviours", "trees"])
def test_decision_code_reads_no_wall_clock(package):
    offenders = [rel for rel, text in python_files(package) if WALL_CLOCK.search(text)]
    assert offenders == []


def test_leaves_import_nothing_above_them():
    upper = re.compile(r"^\s*(from|import) (mission|behaviours|trees)\b", re.M)
    offenders = [rel for leaf in ("perception", "localization", "planning")
                 for rel, text in python_files(leaf) if upper.search(text)]
    assert offenders == []


# the detector's training code needs the optional `train` extra (torch); nothing else may
TORCH_PACKAGE = "mission.detector_training"


def test_every_module_outside_the_ros_adapter_imports_without_ros():
    for package in CORE:
        module = importlib.import_module(package)
        for info in pkgutil.walk_packages(module.__path__, prefix=f"{package}."):
            if info.name.startswith("mission.ros"):
                continue
            try:
                importlib.import_module(info.name)
            except ModuleNotFoundError as err:
                # without torch installed, only the training package may miss it
                if not (err.name == "torch" and info.name.startswith(TORCH_PACKAGE + ".")):
                    raise


# --- Floors and cycles -------------------------------------------------------------------------
# Each package imports only packages on a lower floor; perception and localization share a floor
# and never import each other. Inside mission/ the CLI (cli.py, commands/) sits on top.
FLOORS = {"planning": 0, "perception": 1, "localization": 1, "behaviours": 2, "trees": 3, "mission": 4}
MISSION_CLI = ("mission.cli", "mission.commands")


def module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules():
    """{module name: path} for every .py file of the project packages (the ROS adapter too)."""
    return {module_name(path): path for package in FLOORS for path in sorted((ROOT / package).rglob("*.py"))}


def imports_of(name, path, modules):
    """(imported project module, line) for every import in ``path`` (function-local and
    TYPE_CHECKING ones too), resolved to the deepest project module it names."""
    is_package = path.name == "__init__.py"
    found = []

    def resolve(dotted):
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")[: len(name.split(".")) - node.level + (1 if is_package else 0)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                       for alias in node.names]
        else:
            continue
        for target in targets:
            resolved = resolve(target)
            if resolved and resolved != name:
                found.append((resolved, node.lineno))
    return found


def import_graph():
    """{module: [(imported module, 'file:line')]} over the project's own modules."""
    modules = project_modules()
    return {name: [(target, f"{path.relative_to(ROOT).as_posix()}:{line}")
                   for target, line in imports_of(name, path, modules)]
            for name, path in modules.items()}


def package_of(module):
    return module.split(".")[0]


def upward_imports(graph):
    """'file:line: ...' for every import of a package on the same or a higher floor."""
    return [f"{where}: {src} (floor {FLOORS[package_of(src)]}) imports {dst} "
            f"(floor {FLOORS[package_of(dst)]})"
            for src, edges in graph.items() for dst, where in edges
            if package_of(src) != package_of(dst) and FLOORS[package_of(dst)] >= FLOORS[package_of(src)]]


def test_floors_only_look_down():
    assert upward_imports(import_graph()) == []


def test_the_floor_check_names_an_upward_import():
    graph = {"behaviours.base": [("mission.runner", "behaviours/base.py:7"), ("planning.rules", "behaviours/base.py:8")],
             "perception.camera": [("localization.se2", "perception/camera.py:3")]}
    assert upward_imports(graph) == [
        "behaviours/base.py:7: behaviours.base (floor 2) imports mission.runner (floor 4)",
        "perception/camera.py:3: perception.camera (floor 1) imports localization.se2 (floor 1)"]


def test_the_import_parser_sees_local_and_relative_imports(tmp_path):
    path = tmp_path / "mod.py"
    path.write_text("import os\nfrom . import sibling\n\ndef f():\n    from pkg.deep import thing\n")
    modules = {"pkg.mod": path, "pkg.sibling": path, "pkg.deep": path}
    assert imports_of("pkg.mod", path, modules) == [("pkg.sibling", 2), ("pkg.deep", 5)]


def test_only_the_cli_imports_the_cli():
    offenders = [f"{where}: {src} imports {dst}"
                 for src, edges in import_graph().items() for dst, where in edges
                 if dst.startswith(MISSION_CLI) and not src.startswith(MISSION_CLI)]
    assert offenders == []


def strongly_connected_components(graph):
    """Tarjan's algorithm (iterative): the components of a {node: [node]} graph."""
    index, low, on_stack, stack, components = {}, {}, set(), [], []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                components.append(component)
    return components


def cycles(edges):
    """One message per import cycle in ``edges`` ({node: [(node, 'file:line')]}), naming the
    imports that close it."""
    graph = {node: sorted({dst for dst, _ in out}) for node, out in edges.items()}
    messages = []
    for component in strongly_connected_components(graph):
        if len(component) > 1:
            inside = sorted({f"{where}: {src} -> {dst}" for src in component
                             for dst, where in edges[src] if dst in component})
            messages.append(f"cycle {sorted(component)}: " + "; ".join(inside))
    return messages


def test_no_import_cycle_between_modules():
    assert cycles(import_graph()) == []


def test_no_import_cycle_between_packages():
    packages = {package: [] for package in FLOORS}
    for src, out in import_graph().items():
        packages[package_of(src)] += [(package_of(dst), where) for dst, where in out
                                      if package_of(dst) != package_of(src)]
    assert cycles(packages) == []


def room_of(module):
    """The folder a module lies in, or the module itself when it lies at a package's top:
    ``mission.bench.batch`` -> ``mission.bench``, ``mission.judge`` -> ``mission.judge``."""
    return ".".join(module.split(".")[:2])


def test_no_import_cycle_between_folders():
    """A sub-folder counts as one room, as a structure drawing shows it: a file beside it that
    imports it may not be imported back by anything inside it."""
    rooms = {}
    for src, out in import_graph().items():
        rooms.setdefault(room_of(src), []).extend(
            (room_of(dst), where) for dst, where in out if room_of(dst) != room_of(src))
    for out in list(rooms.values()):
        for dst, _ in out:
            rooms.setdefault(dst, [])
    assert cycles(rooms) == []


def test_rooms_are_folders_or_top_level_files():
    assert room_of("mission.bench.batch") == "mission.bench"
    assert room_of("mission.bench") == "mission.bench"
    assert room_of("mission.judge") == "mission.judge"
    assert room_of("perception.detectors.color") == "perception.detectors"


def test_the_cycle_finder_finds_a_cycle():
    edges = {"a": [("b", "a.py:1")], "b": [("c", "b.py:2")], "c": [("a", "c.py:3")], "d": [("a", "d.py:1")]}
    assert cycles(edges) == ["cycle ['a', 'b', 'c']: a.py:1: a -> b; b.py:2: b -> c; c.py:3: c -> a"]
    assert cycles({"a": [("b", "a.py:1")], "b": []}) == []


# --- Small pieces ------------------------------------------------------------------------------
# No source file of the project packages (the ROS adapter too; not tests/ or benchmarks/) over
# MAX_FILE_LINES lines; no function (methods and nested functions too, counted from its ``def``
# line to its last line) over MAX_FUNCTION_LINES in the decision code and the runner.
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 80
RUNNER_FILES = ("mission/runner.py", "mission/sim/run.py")
# being split in issue 12: the lead empties these when those branches are merged
LONG_FILES_ALLOWED: tuple = ()
LONG_FUNCTIONS_ALLOWED: tuple = ()


def source_files():
    """{'package/file.py': path} for every .py file of the project packages."""
    return {path.relative_to(ROOT).as_posix(): path
            for package in FLOORS for path in sorted((ROOT / package).rglob("*.py"))}


def decision_and_runner_files():
    """The files whose functions are kept short: behaviours/, trees/ and RUNNER_FILES."""
    return {rel: path for rel, path in source_files().items()
            if rel.startswith(("behaviours/", "trees/")) or rel in RUNNER_FILES}


def long_files(files, limit):
    """{'file': lines} for every file of ``files`` ({'file': path}) over ``limit`` lines."""
    sizes = {rel: len(path.read_text().splitlines()) for rel, path in files.items()}
    return {rel: n for rel, n in sizes.items() if n > limit}


def long_functions(files, limit):
    """{'file:function': 'file:line: N lines'} for every function (methods and nested ones
    too) over ``limit`` lines, counted from its ``def`` line to its last."""
    out = {}
    for rel, path in files.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out[f"{rel}:{node.name}"] = f"{rel}:{node.lineno}: {n} lines"
    return out


def unlisted(offenders, allowed):
    """The offenders ({key: what}) whose key is not in ``allowed``."""
    return {key: what for key, what in offenders.items() if key not in allowed}


def test_no_source_file_over_600_lines():
    assert unlisted(long_files(source_files(), MAX_FILE_LINES), LONG_FILES_ALLOWED) == {}


def test_no_function_over_80_lines_in_behaviours_trees_and_the_runner():
    assert [rel for rel in RUNNER_FILES if rel not in source_files()] == []   # named right
    offenders = long_functions(decision_and_runner_files(), MAX_FUNCTION_LINES)
    assert unlisted(offenders, LONG_FUNCTIONS_ALLOWED) == {}


def test_the_allow_lists_hold_only_offenders():
    """An entry that is no longer too long comes off its list: the lists only shrink."""
    files = long_files(source_files(), MAX_FILE_LINES)
    functions = long_functions(decision_and_runner_files(), MAX_FUNCTION_LINES)
    assert [rel for rel in LONG_FILES_ALLOWED if rel not in files] == []
    assert [name for name in LONG_FUNCTIONS_ALLOWED if name not in functions] == []


def test_the_size_checks_name_a_new_offender(tmp_path):
    short, long_ = tmp_path / "short.py", tmp_path / "long.py"
    short.write_text("def f():\n    return 1\n")
    long_.write_text(textwrap.dedent("""\
        class C:
            def short(self):
                return 1

        def long():
            a = 1
            b = 2
            c = 3

            def nested():
                return a + b + c
            return nested
        """))
    files = {"pkg/short.py": short, "pkg/long.py": long_}
    assert long_files(files, 10) == {"pkg/long.py": 12}
    assert long_files(files, 12) == {}
    assert long_functions(files, 3) == {"pkg/long.py:long": "pkg/long.py:5: 8 lines"}
    assert long_functions(files, 1) == {"pkg/short.py:f": "pkg/short.py:1: 2 lines",
                                        "pkg/long.py:short": "pkg/long.py:2: 2 lines",
                                        "pkg/long.py:long": "pkg/long.py:5: 8 lines",
                                        "pkg/long.py:nested": "pkg/long.py:10: 2 lines"}
    assert unlisted(long_files(files, 10), ("pkg/other.py",)) == {"pkg/long.py": 12}
    assert unlisted(long_files(files, 10), ("pkg/long.py",)) == {}
    assert unlisted(long_functions(files, 1), ("pkg/long.py:long", "pkg/long.py:short", "pkg/long.py:nested")) == {
        "pkg/short.py:f": "pkg/short.py:1: 2 lines"}
