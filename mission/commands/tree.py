"""``cone-mission tree``: render the mission tree (structure, or its state in a run folder).

Formats: unicode, ascii (text), dot (Graphviz source), svg and png (need Graphviz's
``dot`` program). With ``--run DIR --at T`` the tree is drawn as it stood at sim time T of
a run folder's ``ticks.jsonl``, each node marked with its status.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Optional

import py_trees
from py_trees.common import Status

from behaviours.config import MissionConfig, load_config
from behaviours.robot import NullRobot
from mission.commands.argtypes import finite_float
from planning.errors import InputError
from planning.geometry import Pose2D

FORMATS = ("unicode", "ascii", "dot", "svg", "png")
STATUS_COLOURS = {"SUCCESS": "green", "FAILURE": "red", "RUNNING": "blue", "INVALID": "gray"}
DISPLAY_NAMESPACE = "/mission_display"


def build_for_display(config: MissionConfig) -> py_trees.behaviour.Behaviour:
    """The tree's structure over the empty-world port (it is drawn, never ticked), in a
    blackboard namespace of its own."""
    from trees.mission_tree import build_root

    return build_root(config, NullRobot(), namespace=DISPLAY_NAMESPACE)


def load_tick(run_dir: Path, at: float) -> dict:
    """The tree as the last ticks.jsonl record with ``t <= at`` left it (the first record if
    ``at`` is earlier): the records are compact (only what changed, mission.runfolder.TickDelta)
    or full, merged in order (mission.runfolder.merge_ticks)."""
    from mission.runfolder import merge_ticks

    path = run_dir / "ticks.jsonl"
    if not path.is_file():
        raise InputError("no ticks.jsonl in the run folder", str(run_dir))
    chosen: Optional[dict] = None
    try:
        with path.open(encoding="utf-8") as handle:
            for number, line in enumerate(handle, start=1):
                if not line.strip():
                    continue
                try:
                    record = json.loads(line)
                    t = float(record["t"])
                except (ValueError, KeyError, TypeError):
                    if not line.endswith("\n"):
                        break  # the half-written last record of a run that was killed
                    raise InputError("not a tick record", str(path), number) from None
                if chosen is not None and t > at:
                    break
                chosen = merge_ticks(chosen or {}, record)
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", str(path)) from None
    if chosen is None:
        raise InputError("no tick records", str(path))
    return chosen


def apply_statuses(root: py_trees.behaviour.Behaviour, statuses: dict[str, str]) -> None:
    for node in root.iterate():
        name = statuses.get(node.name)
        if name in Status.__members__:
            node.status = Status[name]


def dot_graph(root: py_trees.behaviour.Behaviour, with_status: bool):
    graph = py_trees.display.dot_tree(root)
    graph.set_name("mission_tree")
    if with_status:
        by_name = {node.name: node.status.name for node in root.iterate()}
        for node in graph.get_nodes():
            label = node.get_name().strip('"')
            status = by_name.get(label)
            if status:
                node.set("color", STATUS_COLOURS.get(status, "black"))
                node.set("penwidth", "3" if status != "INVALID" else "1")
                node.set("xlabel", status.lower())
    return graph


def render(root: py_trees.behaviour.Behaviour, fmt: str, with_status: bool = False) -> bytes | str:
    if fmt == "unicode":
        return py_trees.display.unicode_tree(root, show_status=with_status)
    if fmt == "ascii":
        return py_trees.display.ascii_tree(root, show_status=with_status)
    source = dot_graph(root, with_status).to_string()
    if fmt == "dot":
        return source
    dot = shutil.which("dot")
    if dot is None:
        raise InputError(f"--format {fmt} needs Graphviz's 'dot' program, which is not installed "
                         "(Debian/Ubuntu: apt-get install graphviz); --format dot prints the source")
    done = subprocess.run([dot, f"-T{fmt}"], input=source.encode(), capture_output=True, timeout=60)
    if done.returncode != 0:
        raise RuntimeError(f"dot failed: {done.stderr.decode(errors='replace').strip()}")
    return done.stdout


BINARY_FORMATS = ("png",)


def write_output(path: str, output: bytes | str) -> None:
    """Write the rendering to ``path``; a missing or read-only folder is an InputError."""
    try:
        with open(path, "wb" if isinstance(output, bytes) else "w",
                  **({} if isinstance(output, bytes) else {"encoding": "utf-8"})) as handle:
            handle.write(output)
    except OSError as err:
        raise InputError(f"cannot write ({err.strerror or err})", file=path, field="--output") from None


def run(args: argparse.Namespace) -> int:
    if args.format in BINARY_FORMATS and not args.output and sys.stdout.isatty():
        raise InputError(f"--format {args.format} is binary and stdout is a terminal: "
                         f"give -o FILE.{args.format} (or pipe the output)")
    if args.at is not None and args.run is None:
        raise InputError("--at needs --run DIR (a time of which run?)", field="--at")
    if args.run is not None and args.config is not None:
        raise InputError("--config and --run exclude each other: with --run the tree is drawn as the "
                         "run recorded it", field="--config")
    config = load_config(args.config) if args.config else MissionConfig(start=Pose2D(0, 0), goal=Pose2D(0, 0))
    root = build_for_display(config)
    with_status = False
    if args.run is not None:
        record = load_tick(Path(args.run), args.at if args.at is not None else float("inf"))
        apply_statuses(root, record.get("status", {}))
        with_status = True
        print(f"tick {record.get('tick')} at t = {record.get('t')} s, active branch: "
              f"{record.get('active_branch') or '-'}", file=sys.stderr)
    output = render(root, args.format, with_status)
    if args.output:
        write_output(args.output, output)
    elif isinstance(output, bytes):
        sys.stdout.buffer.write(output)
    else:
        print(output)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("tree", help="render the mission behaviour tree",
                            description="Render the mission tree built from a config, or its state "
                                        "at a time of a run folder.")
    parser.add_argument("--format", choices=FORMATS, default="unicode", help="output format (default unicode)")
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    parser.add_argument("--config", metavar="FILE", help="mission YAML or the seed's path_config.txt")
    parser.add_argument("--run", metavar="DIR", help="a run folder: draw the tree state from its ticks.jsonl")
    parser.add_argument("--at", metavar="T", type=finite_float, help="with --run: sim time in s (default: the end)")
    parser.set_defaults(func=run)
