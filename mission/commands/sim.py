"""``cone-mission sim``: run a whole mission in the headless simulator and write its run folder.

Options beyond the run itself: ``--config`` (mission settings: a mission YAML, whose start and
goal the scenario replaces, or the seed's path_config.txt), ``--no-mcap`` (no run.mcap),
``--mcap-images`` (rate of the rendered camera's images in run.mcap), ``--live [--port]``
(serve the run to the Foxglove app on 127.0.0.1 while it goes, at real time unless
``--realtime`` says otherwise).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

from mission.commands.argtypes import non_negative_int, positive_float
from mission.interrupts import StopOnSignal


def check(scenario, grid, label: str) -> int:
    """``sim --check``: the places were checked already; a legal route (exit 1 without one)."""
    from mission.scenario_check import legal_route_problem

    problem = legal_route_problem(scenario, grid)
    if problem:
        print(f"FAILED: no_legal_path: {label}: {problem}")
        return 1
    print(f"ok: {label}: start, goal, {len(scenario.cones)} cone(s) and {len(scenario.kidnaps)} "
          f"kidnap target(s) on free ground; a legal route reaches the goal")
    return 0


def image_rate(text: str):
    """``--mcap-images``: a rate in Hz (0 = none) or ``all``; None means every rendered frame."""
    if text == "all":
        return None
    try:
        hz = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz or 'all', got {text!r}") from None
    if not hz >= 0 or hz == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite rate >= 0, got {text!r}")
    return hz


def mission_settings(path):
    """The mission config of ``--config`` (start/goal optional: the scenario has them), or None."""
    if not path:
        return None
    from behaviours.config import load_config

    return load_config(path, require_poses=False)


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    stop = getattr(args, "stop", None)  # mission.cli's, set up before the CLI started
    if stop is not None:
        return _run(args, stop, started)
    with StopOnSignal() as stop:
        return _run(args, stop, started)


def _run(args: argparse.Namespace, stop: StopOnSignal, started: float) -> int:
    from mission.runguard import claim_run_folder
    from mission.scenario import default_scenario, load_scenario
    from mission.scenario_check import check_geometry
    from mission.sim.run import RunOptions, load_grid, run_scenario
    from planning.errors import InputError

    scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    grid = load_grid(scenario)
    check_geometry(scenario, grid)
    label = args.scenario or "the bundled mission"
    if args.check:
        return check(scenario, grid, label)
    config = mission_settings(args.config)
    seed = scenario.seed if args.seed is None else args.seed
    name = Path(args.scenario).stem if args.scenario else "default"
    if args.port is not None and not args.live:
        raise InputError("--port needs --live", field="--port")
    realtime = args.realtime
    live = None
    params = None
    if args.detector:
        import dataclasses

        from mission.sim.params import SimParams
        from perception.detectors import make_detector
        make_detector(args.detector)          # a bad spec or model file: exit 2 before the run
        params = SimParams()
        params.camera = dataclasses.replace(params.camera, detector=args.detector)
    folder = claim_run_folder(Path(args.out) if args.out else None, force=args.force,
                              default=Path("runs") / f"{name}-seed{seed}")
    # with --json, stdout carries the summary alone (py_trees prints its warnings on stdout)
    with folder, contextlib.redirect_stdout(sys.stderr if args.json else sys.stdout):
        print(f"run folder: {folder.target}", file=sys.stderr, flush=True)
        if args.live:
            from mission.mcap.live import DEFAULT_PORT, LiveSink, LiveUnavailable, live_topics

            if realtime is None:
                realtime = 1.0
            port = DEFAULT_PORT if args.port is None else args.port
            if not 0 <= port <= 65535:
                raise InputError(f"must be 0..65535, got {port}", field="--port")
            try:
                live = LiveSink(live_topics(args.camera), port=port)
            except LiveUnavailable as err:
                raise InputError(str(err), field="--live") from None
            print(f"live view: {live.url} (Foxglove app: Open connection -> Foxglove WebSocket; "
                  f"layout ros/foxglove_layout.json)", file=sys.stderr, flush=True)
        from mission.mcap.writer import McapUnavailable

        try:
            summary = run_scenario(scenario, RunOptions(
                seed=seed, out_dir=folder.write_dir, quiet=args.quiet, realtime=realtime or 0.0,
                show_tree=args.show_tree, localization=args.localization, stream=sys.stderr,
                camera=args.camera, config=config, mcap=not args.no_mcap, live=live,
                mcap_image_hz=args.mcap_images, interrupted=stop, started_at=started, grid=grid,
                precheck=True, params=params))
        except McapUnavailable as err:
            raise InputError(str(err), field="run.mcap") from None
        finally:
            if live is not None:
                live.close()
        folder.commit()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(verdict_line(summary, folder.target))
    if stop.exit_status is not None:
        return stop.exit_status
    return 0 if summary["success"] else 1


def verdict_line(summary: dict, out: Path) -> str:
    """The one-line verdict the command prints (stdout)."""
    verdict = "SUCCESS" if summary["success"] else ("INTERRUPTED" if summary["reason"] == "interrupted" else "FAILED")
    if summary["reason"] == "no_legal_path" and summary.get("no_legal_path_detail"):
        return f"FAILED: no_legal_path before the run started: {summary['no_legal_path_detail']}; run folder {out}"
    return (f"{verdict}: {summary['reason']} after {summary['sim_time_s']:.1f} s sim "
            f"({summary['wall_time_s']:.1f} s wall in all, x{summary['realtime_factor']:.0f} real time in "
            f"the loop, {summary['cpu_time_s']:.1f} s CPU); "
            f"gates {summary['gates_passed']}, violations {summary['cone_violations']}, "
            f"collisions {summary['collisions']}, kidnaps {summary['kidnaps']} "
            f"({summary['kidnaps_recovered']} recovered); run folder {out}")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("sim", help="run a mission in the headless simulator",
                            description="Run the mission tree against a simulated TurtleBot4 in a scenario "
                                        "(default: the bundled mission) and write a run folder (with run.mcap "
                                        "for Foxglove and ros2 bag). Exit 0 on "
                                        "success, 1 on failure, 2 on bad input, 130/143 when interrupted "
                                        "by SIGINT/SIGTERM (the run folder is still complete, reason "
                                        "interrupted).")
    parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the bundled mission)")
    parser.add_argument("--seed", type=non_negative_int, help="random seed >= 0 (overrides the scenario's)")
    parser.add_argument("--out", metavar="DIR",
                        help="run folder (default: a fresh runs/<scenario>-seed<N>[-K]); one that holds files "
                             "is refused unless --force")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out folder (atomically, at the end of the run)")
    parser.add_argument("--config", metavar="FILE",
                        help="mission settings: a mission YAML (its start/goal, if any, are replaced by the "
                             "scenario's) or the seed's path_config.txt")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--realtime", type=positive_float, default=None, metavar="FACTOR",
                        help="pace at FACTOR (> 0) x real time (default: as fast as possible; 1 with --live)")
    parser.add_argument("--check", action="store_true",
                        help="only check the scenario against its map (places, a legal route) and exit: "
                             "0 fine, 1 no legal route, 2 bad input")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--show-tree", action="store_true", help="print the tree whenever the active branch changes")
    parser.add_argument("--localization", choices=("mcl", "truth"), default="mcl",
                        help="pose estimate: mcl (default, Monte Carlo localization on the simulated scan) or truth (odometry + drift, snapped to the truth on relocalization)")
    parser.add_argument("--camera", choices=("geometric", "rendered"), default="geometric",
                        help="camera: geometric (projected boxes, fast) or rendered (RGB-D images through "
                             "the robot's detector -> colour -> waypoint pipeline)")
    parser.add_argument("--no-mcap", action="store_true", help="write no run.mcap")
    parser.add_argument("--mcap-images", type=image_rate, default=1.0, metavar="HZ|all",
                        help="with --camera rendered: RGB + depth images in run.mcap at HZ of sim time "
                             "(default 1; 0 = none; all = every rendered frame)")
    parser.add_argument("--live", action="store_true",
                        help="serve the run to the Foxglove app over WebSocket on 127.0.0.1 while it runs")
    parser.add_argument("--port", type=int, default=None, metavar="PORT",
                        help="with --live: TCP port (default 8765; 0 = any free port, printed)")
    parser.add_argument("--detector", default=None, metavar="SPEC",
                        help="with --camera rendered: the pipeline's detector (color, learned, learned-flip, onnx:M.onnx; "
                             "default: perception's default detector)")
    parser.set_defaults(func=run, graceful_stop=True)
