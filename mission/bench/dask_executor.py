"""Bench batches on a Dask distributed cluster (``cone-mission bench --scheduler ADDRESS``).

:func:`run_on_dask` sends each bench task (one scenario index) to the cluster at ``address``
(``tcp://host:8786``, or a ``distributed.Client``/``LocalCluster`` given directly) and returns the
rows as they complete, feeding ``on_row`` (the progress bar). Every row is what a local run
gives for the same map, seed and index (the generator's RNG and the run's seed come from the
task, nothing from the worker), so the table equals a local run's. A task that fails on the
cluster (its worker died, it could not be unpickled, a BaseException escaped the run) becomes
an ``error`` row naming what happened; the batch goes on.

The map travels with the task: its YAML and image bytes go with every task, and a worker that
does not see the map at the same path writes them to a cache folder of its own and uses that.
Run folders (``--out``) are written by the workers at the path given, so ``--out`` needs a
filesystem the workers share with the client. Workers need the project (and ``dask
distributed``) installed, nothing else. One mission runs at a time per worker process (the
mission tree's blackboard is process-wide): start workers with ``--nthreads 1`` and as many
``--nworkers`` as cores; a worker with more threads still runs its missions one after another.

Needs the optional extra ``dask`` (``pip install 'cone-mission[dask]'``).
"""
from __future__ import annotations

import hashlib
import tempfile
import threading
from pathlib import Path
from typing import Any, Callable, Optional

import yaml

_ONE_AT_A_TIME = threading.Lock()


def map_bundle(map_path: str) -> dict[str, bytes]:
    """The map's YAML and image files by name (the image as the YAML names it, relative to it)."""
    path = Path(map_path)
    files = {path.name: path.read_bytes()}
    image = (yaml.safe_load(files[path.name]) or {}).get("image")
    if isinstance(image, str) and not Path(image).is_absolute():
        files[image] = (path.parent / image).read_bytes()
    return files


def _local_map(map_path: str, bundle: dict[str, bytes]) -> str:
    """``map_path`` when this machine has it with the same bytes, else a copy written from the
    bundle into a cache folder (one per map content)."""
    path = Path(map_path)
    if path.is_file() and path.read_bytes() == bundle.get(path.name):
        return map_path
    digest = hashlib.sha256(b"".join(k.encode() + v for k, v in sorted(bundle.items()))).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"cone-mission-maps-{digest}"
    for name, data in bundle.items():
        target = folder / name
        if not target.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_suffix(target.suffix + ".part")
            partial.write_bytes(data)
            partial.replace(target)
    return str(folder / path.name)


def run_task(task: tuple, bundle: dict[str, bytes], job: Callable[[tuple], dict]) -> dict:
    """One bench task on a worker: the map made local, then ``job`` (the batch's own job
    function, the same one a local run calls)."""
    index, map_path, *rest = task
    with _ONE_AT_A_TIME:
        return job((index, _local_map(map_path, bundle), *rest))


def _error_row(task: tuple, err: BaseException) -> dict:
    from mission.bench.generator import scenario_seed

    index, _, base_seed = task[:3]
    return {"index": index, "seed": scenario_seed(base_seed, index), "success": False, "reason": "error",
            "error": f"dask task failed: {type(err).__name__}: {err}"}


def run_on_dask(tasks: list[tuple], address: Any, on_row: Callable[[dict], None],
                timeout_s: Optional[float] = None, *, job: Callable[[tuple], dict]) -> list[dict]:
    """Run bench ``tasks`` (``job``'s tuples: mission.bench.batch's job function) on the Dask
    cluster at ``address``; rows in completion order, each passed to ``on_row``. ``timeout_s``: how long to wait for the
    scheduler (None: Dask's default)."""
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise RuntimeError("--scheduler needs dask distributed: pip install 'cone-mission[dask]'") from err
    if not tasks:
        return []
    own = not isinstance(address, Client)
    kwargs = {} if timeout_s is None else {"timeout": timeout_s}
    client = Client(address, **kwargs) if own else address
    try:
        bundle = map_bundle(tasks[0][1])
        [shared] = client.scatter([bundle], broadcast=True)  # one future: the map's files, on every worker
        futures = {client.submit(run_task, task, shared, job, pure=False, key=f"cone-bench-{task[0]}-{id(tasks)}"): task
                   for task in tasks}
        rows = []
        for future in as_completed(futures):
            try:
                row = future.result()
            except BaseException as err:  # noqa: BLE001 - one failed task is a row, not the end
                if isinstance(err, KeyboardInterrupt):
                    raise
                row = _error_row(futures[future], err)
            rows.append(row)
            on_row(row)
        return rows
    finally:
        if own:
            client.close()
