"""`acsla sweep --grid GRID.yaml --out DIR`: a grid of scenario overrides, one output folder per cell.

A grid names its axes: a scenario field with a list of values, or named variants (each a set of
fields); its cells are their cross product. A cell is an `acsla evaluate` folder (`run:
evaluate`: the grid's policies flown on the cell's scenario) or an `acsla train` run folder
(`run: train`: a training config with the cell's scenario, and training fields `train.*`) with
the trained policy's evaluation in `eval/`. Cells live under DIR, named by their axes' values.

Each cell runs in one worker: a process of a local pool, or a Ray worker of acsla.cluster's
executor (the same workers, checks and bad-input errors as `acsla evaluate --backend ray`).
Inside its cell a worker resumes what is there: evaluate skips the episodes on file, train
continues from its checkpoint. A cell that finishes writes `cell.json` (finished: true, with
what it ran), so a rerun skips it. The driver writes `summary.csv` and `summary.md` at the end
from every cell's own episodes.csv.
"""
from __future__ import annotations

import copy
import csv
import itertools
import json
import re
import shutil
import time
import uuid
from concurrent.futures import Executor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from acsla.config import ConfigError, build, read_yaml

RUNS = ("evaluate", "train")
ALGORITHMS = ("dqn", "ddpg")
TRAINING = "train."  # an axis or variant key with this prefix sets a training-config field
UNSEEN_SEED = 1000  # train runs: first evaluation seed by default (as `acsla demo`: unseen in training)
CELL_FILE = "cell.json"
SWEEP_FILE = "sweep.json"
SUMMARY_METRICS = ("search_time", "accuracy", "hit_k_max", "collisions", "final_entropy")
RESERVED = ("cell", "policy", "episodes", *SUMMARY_METRICS)  # the summary's own columns: no axis may take these names


# --- the grid file ---------------------------------------------------------------------------
@dataclass(frozen=True)
class EvaluateSettings:
    policies: list[str] = field(default_factory=list)  # run: evaluate: baselines or checkpoints; run: train: none (the trained policy)
    episodes: int = 20  # per cell and policy
    seed: int | None = None  # episode e uses seed + e (null: the scenario's seed; train runs: 1000)

    def check(self, prefix: str) -> None:
        if self.episodes < 1:
            raise ConfigError(f"{prefix}.episodes", f"must be >= 1, got {self.episodes}")


@dataclass(frozen=True)
class TrainSettings:
    algorithm: str = "dqn"
    config: str | None = None  # training config: beside the grid, a path, or a name in train/ (null: train/<algorithm>.yaml)
    settings: dict[str, Any] = field(default_factory=dict)  # training-config fields every cell shares (dotted paths)

    def check(self, prefix: str) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(f"{prefix}.algorithm", f"must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")


@dataclass(frozen=True)
class GridFile:
    run: str = "evaluate"  # evaluate: fly evaluate.policies in each cell; train: train, then fly the trained policy
    scenario: str | None = None  # a shipped name or a YAML path (null: paper, or the training config's env.scenario)
    overrides: dict[str, Any] = field(default_factory=dict)  # scenario fields every cell shares
    axes: dict[str, Any] = field(default_factory=dict)  # field: [values], or name: {label: {field: value, ...}}
    evaluate: EvaluateSettings = field(default_factory=EvaluateSettings)
    train: TrainSettings = field(default_factory=TrainSettings)

    def check(self, prefix: str) -> None:
        if self.run not in RUNS:
            raise ConfigError("run", f"must be one of {', '.join(RUNS)}, got {self.run!r}")
        if self.run == "evaluate" and not self.evaluate.policies:
            raise ConfigError("evaluate.policies", "name at least one policy to fly in each cell")
        if self.run == "train" and self.evaluate.policies:
            raise ConfigError("evaluate.policies", "only with run: evaluate (a train cell flies the policy it trained)")


# --- cells -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class CellJob:
    """What a worker needs to run one cell (plain data, pickled to the worker)."""

    name: str
    run: str
    scenario: dict[str, Any]  # the scenario the cell's episodes fly (Scenario.to_dict())
    policies: list[str]  # run: evaluate (checkpoint paths made absolute); train: []
    episodes: int
    seed: int
    train: dict[str, Any] | None  # run: train: {"algorithm": ..., "config": the training config without run.out}
    spec: dict[str, Any]  # what the cell runs, as JSON data: a finished cell whose spec is unchanged is skipped


def results_folder(folder: Path, run: str) -> Path:
    """A cell's evaluation folder: the cell itself, or eval/ beside its training run."""
    return folder / "eval" if run == "train" else folder


def flown(job: CellJob, folder: Path) -> list[str]:
    """The policies a cell flies, as its episodes.csv names them."""
    return [str(folder / "checkpoint.pt")] if job.run == "train" else job.policies


@dataclass(frozen=True)
class Cell:
    name: str  # its folder under the sweep's --out
    axes: dict[str, str]  # axis -> the value's label (the summary's columns)
    policies: list[str]  # the policies as the summary names them
    job: CellJob

    def results(self, out: Path) -> Path:
        """Its evaluation folder in the sweep folder `out`."""
        return results_folder(Path(out).resolve() / self.name, self.job.run)


@dataclass(frozen=True)
class Grid:
    file: GridFile
    source: str  # where it was read from (for the summary)
    cells: list[Cell]


def load_grid(path: str | Path) -> Grid:
    """A grid from YAML: a path, or the name of one shipped in train/. Every cell is built and
    validated here, so a bad field (in any cell) is one ConfigError before anything runs."""
    from acsla import paths

    path = Path(path)
    if not path.exists() and (paths.TRAIN / path).exists():
        path = paths.TRAIN / path
    return grid_from(read_yaml(path, what="--grid"), path)


def grid_from(data: dict[str, Any], path: Path) -> Grid:
    """A grid from its YAML data; `path` is where relative paths in it are looked up first."""
    spec = build(GridFile, data)
    choices = [(axis, _choices(spec, axis, values)) for axis, values in spec.axes.items()]
    _check_disjoint(choices, _config_class(spec.train.algorithm))
    make = _train_job if spec.run == "train" else _evaluate_job
    context = _train_context(spec, path) if spec.run == "train" else _evaluate_context(spec, path)
    cells, seen = [], {}
    for combo in itertools.product(*(c for _, c in choices)):
        labels = {axis: label for (axis, _), (label, _) in zip(choices, combo)}
        fields = {k: v for _, changes in combo for k, v in changes.items()}
        name = "__".join(f"{axis}={label}" for axis, label in labels.items()) or "base"
        name = re.sub(r"[^A-Za-z0-9._=+-]+", "_", name)
        if name in seen:
            raise ConfigError("axes", f"cells {seen[name]} and {labels} have the same folder name {name!r}: give their values distinct labels")
        seen[name] = labels
        try:
            job = make(spec, context, name, {k: v for k, v in fields.items() if not k.startswith(TRAINING)}, {k[len(TRAINING):]: v for k, v in fields.items() if k.startswith(TRAINING)})
        except ConfigError as err:
            raise ConfigError(f"{path.name}, cell {name}: {err.field}", err.rule) from None
        shown = [f"ACSLA-{spec.train.algorithm.upper()}"] if spec.run == "train" else spec.evaluate.policies
        cells.append(Cell(name, labels, shown, job))
    return Grid(spec, str(path), cells)


def _choices(spec: GridFile, axis: str, values: Any) -> list[tuple[str, dict[str, Any]]]:
    """An axis's values as (label, fields set) pairs."""
    where = f"axes.{axis}"
    if axis in RESERVED or axis.endswith("_se"):
        raise ConfigError(where, f"an axis may not be named {axis!r} (a column of the summary; reserved: {', '.join(RESERVED)})")
    if isinstance(values, dict) and values:  # named variants
        out = []
        for label, fields in values.items():
            if not isinstance(fields, dict):
                raise ConfigError(f"{where}.{label}", f"a variant is a mapping of fields to values ({{}} for none), got {fields!r}")
            out.append((str(label), dict(fields)))
    elif isinstance(values, list) and values:
        out = [(_label(v), {axis: v}) for v in values]
    else:
        raise ConfigError(where, f"must be a non-empty list of values or a mapping of named variants, got {values!r}")
    labels = [label for label, _ in out]
    if len(set(labels)) < len(labels):
        raise ConfigError(where, f"repeats a value: {labels}")
    if spec.run != "train":
        for _, fields in out:
            for key in fields:
                if key.startswith(TRAINING):
                    raise ConfigError(where, f"{key}: training fields (train.*) only with run: train")
    return out


def _label(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "_".join(_label(v) for v in value)
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    return str(value)


def _check_disjoint(choices: list[tuple[str, list[tuple[str, dict]]]], config: type) -> None:
    """No field set by two axes (one would silently win), however each names it."""
    from acsla.config import leaf_paths
    from acsla.scenario import Scenario

    names = {False: leaf_paths(Scenario), True: leaf_paths(config)}

    def canonical(key: str) -> str:
        training = key.startswith(TRAINING)
        path = key[len(TRAINING):] if training else key
        path = path.replace("__", ".")
        paths = names[training].get(path, [path]) if "." not in path else [path]
        return TRAINING * training + (paths[0] if len(paths) == 1 else path)

    owner: dict[str, str] = {}
    for axis, options in choices:
        for key in {canonical(k) for _, fields in options for k in fields}:
            if key in owner:
                raise ConfigError(f"axes.{axis}", f"sets {key}, which axes.{owner[key]} sets too")
            owner[key] = axis


def _beside(path: Path, name: str) -> str:
    """A relative file name in a grid: beside the grid if there, else as given."""
    near = path.parent / name
    return str(near.resolve()) if not Path(name).is_absolute() and near.exists() else name


def _json(data: Any) -> Any:
    """As written to and read back from cell.json (tuples become lists), for comparisons."""
    return json.loads(json.dumps(data))


def _evaluate_context(spec: GridFile, path: Path) -> dict[str, Any]:
    from acsla.cli import _check_policy
    from acsla.evaluate import check_distinct
    from acsla.policies import PLANNERS
    from acsla.searchers import is_checkpoint

    policies = []
    for name in spec.evaluate.policies:
        try:
            _check_policy(name, PLANNERS)
        except ConfigError as err:
            raise ConfigError("evaluate.policies", err.rule) from None
        policies.append(str(Path(name).resolve()) if is_checkpoint(name) else name)  # workers may run elsewhere
    try:  # a policy twice would share its rows' key (and the summary's one entry per policy)
        check_distinct(policy=policies)
    except ConfigError as err:
        raise ConfigError("evaluate.policies", err.rule) from None
    return {"scenario": _beside(path, spec.scenario or "paper"), "policies": policies}


def _check_flyable(policies: list[str], scenario) -> None:
    """Each checkpoint among `policies` can fly this cell's scenario (its θ_max, its shapes): else
    the cell's worker raised the policy's ValueError as a traceback once the sweep was under way."""
    from acsla.cli import _check_policy
    from acsla.policies import PLANNERS
    from acsla.searchers import is_checkpoint

    for name in policies:
        if is_checkpoint(name):
            try:
                _check_policy(name, PLANNERS, scenario)
            except ConfigError as err:
                raise ConfigError("evaluate.policies", err.rule) from None


def _evaluate_job(spec: GridFile, context: dict[str, Any], name: str, scenario_fields: dict[str, Any], training: dict[str, Any]) -> CellJob:
    from acsla.evaluate import recorded_scenario
    from acsla.scenario import load_scenario

    scenario = load_scenario(context["scenario"], {**spec.overrides, **scenario_fields})
    _check_flyable(context["policies"], scenario)
    seed = scenario.seed if spec.evaluate.seed is None else spec.evaluate.seed
    data = scenario.to_dict()
    run = {"run": "evaluate", "scenario": recorded_scenario(data, [scenario.team.num_auvs], [scenario.targets.count]), "policies": spec.evaluate.policies, "episodes": spec.evaluate.episodes, "seed": seed}
    return CellJob(name, "evaluate", data, context["policies"], spec.evaluate.episodes, seed, None, _json(run))


def _config_class(algorithm: str) -> type:
    from acsla.learning.config import DDPGConfig, DQNConfig

    return {"dqn": DQNConfig, "ddpg": DDPGConfig}[algorithm]


def _train_context(spec: GridFile, path: Path) -> dict[str, Any]:
    from acsla import paths
    from acsla.learning.config import load_config

    algorithm = spec.train.algorithm
    config = _beside(path, spec.train.config or f"{algorithm}.yaml")
    if not Path(config).exists() and (paths.TRAIN / config).exists():
        config = str(paths.TRAIN / config)
    try:
        base = load_config(_config_class(algorithm), config, spec.train.settings)
    except ConfigError as err:
        raise ConfigError(f"train.settings: {err.field}" if err.field != "config" else "train.config", err.rule) from None
    scenario = _beside(path, spec.scenario) if spec.scenario else base.env.scenario
    return {"config": config, "base": base, "scenario": scenario}


def _train_job(spec: GridFile, context: dict[str, Any], name: str, scenario_fields: dict[str, Any], training: dict[str, Any]) -> CellJob:
    from acsla.config import to_dict
    from acsla.evaluate import recorded_scenario
    from acsla.learning.config import load_config
    from acsla.scenario import load_scenario

    base = context["base"]
    changes = {**spec.train.settings, **training, "env.scenario": context["scenario"], "env.overrides": {**base.env.overrides, **spec.overrides, **scenario_fields}}
    cfg = to_dict(load_config(_config_class(spec.train.algorithm), context["config"], changes))
    del cfg["run"]["out"]  # the cell's folder, set by the worker
    scenario = load_scenario(cfg["env"]["scenario"], cfg["env"]["overrides"])
    seed = UNSEEN_SEED if spec.evaluate.seed is None else spec.evaluate.seed
    train = {"algorithm": spec.train.algorithm, "config": cfg}
    run = {"run": "train", "train": train, "scenario": recorded_scenario(scenario.to_dict(), [scenario.team.num_auvs], [scenario.targets.count]), "episodes": spec.evaluate.episodes, "seed": seed}
    return CellJob(name, "train", scenario.to_dict(), [], spec.evaluate.episodes, seed, train, _json(run))


# --- one cell, in a worker -------------------------------------------------------------------
def run_cell(job: CellJob, folder: str, token: str) -> dict[str, Any]:
    """Run (or resume) one cell in `folder`; returns what it ran. A ConfigError comes back as
    {"error": [field, rule]}, which the driver raises as its own one-line error (a Ray worker's
    exception would reach it wrapped in Ray's traceback)."""
    from acsla import evaluate as ev
    from acsla.folder_lock import hold
    from acsla.scenario import Scenario

    start = time.perf_counter()
    out = Path(folder)
    try:
        _check_visible(out.parent, token)
        with hold(out, "--out"):
            _write_cell(out, job, finished=False)
            trained = _train(job, out) if job.run == "train" else 0
            results, policies = results_folder(out, job.run), flown(job, out)
            if trained:  # an evaluation on file is of the policy before these steps
                shutil.rmtree(results, ignore_errors=True)
            scenario = build(Scenario, copy.deepcopy(job.scenario))
            targets, num_auvs = [scenario.targets.count], [scenario.team.num_auvs]
            ran: list[dict] = []
            # One episode at a time in this worker (the cells are the parallelism), rows written as they finish
            rows = ev.evaluate(scenario, policies, targets, num_auvs, job.episodes, job.seed, results, progress=False, on_row=ran.append, executor=ThreadPoolExecutor(1))
            ev.report(results, rows, scenario, policies, targets, num_auvs, job.episodes, job.seed)
            _write_cell(out, job, finished=True)
    except ConfigError as err:
        return {"error": [err.field, err.rule]}
    finally:
        ev._ENVS.clear()  # noqa: SLF001 (the next cell flies another scenario: free this one's worlds)
    return {"episodes": len(rows), "ran": len(ran), "trained": trained, "wall": time.perf_counter() - start}


def _check_visible(sweep: Path, token: str) -> None:
    """The driver's folder is this worker's too (on a cluster: a file system every node shares)."""
    import platform

    try:
        seen = json.loads((sweep / SWEEP_FILE).read_text()).get("token")
    except (OSError, ValueError):
        seen = None
    if seen != token:
        raise ConfigError("--out", f"the worker on {platform.node()} does not see the driver's {sweep}: put --out on a file system every node mounts at the same path (docs/cluster.md)")


def _write_cell(out: Path, job: CellJob, finished: bool) -> None:
    (out / CELL_FILE).write_text(json.dumps({"cell": job.name, "finished": finished, "spec": job.spec}, indent=1, sort_keys=True))


def _train(job: CellJob, out: Path) -> int:
    """Train the cell's policy into `out`, or continue its checkpoint; returns the steps trained now."""
    import runpy

    from acsla import paths
    from acsla.config import to_dict
    from acsla.learning.checkpoint import CheckpointError, load_checkpoint

    data = copy.deepcopy(job.train["config"])
    data["run"]["out"] = str(out)
    cfg = build(_config_class(job.train["algorithm"]), data)
    checkpoint = out / "checkpoint.pt"
    state = None
    if checkpoint.exists():
        try:
            state = load_checkpoint(checkpoint, algorithm=job.train["algorithm"])
        except CheckpointError as err:
            raise ConfigError("--out", str(err)) from None
        if _resumable(_on_fields(state["config"], {"algorithm": job.train["algorithm"], "config": to_dict(cfg)})) != _resumable(to_dict(cfg)):
            raise ConfigError("--out", f"{out} holds another training run (its checkpoint's config differs from cell {job.name}'s in more than run.total_steps); use another --out")
    done = state["step"] if state is not None else 0
    if done > cfg.run.total_steps:
        raise ConfigError("--out", f"{out} holds a run of {done} steps, more than cell {job.name}'s run.total_steps ({cfg.run.total_steps}); use another --out")
    if done == cfg.run.total_steps:
        return 0
    main = runpy.run_path(str(paths.TRAIN / f"{job.train['algorithm']}.py"))["main"]
    main(cfg, resume=state is not None, progress=False)
    return cfg.run.total_steps - done


def _resumable(config: dict[str, Any]) -> Any:
    """A training config but for what a resumed run may change: its folder, and how long it runs."""
    config = _json(config)
    for name in ("out", "total_steps"):
        config["run"].pop(name, None)
    return config


def finished(folder: Path, job: CellJob) -> bool:
    """A cell that ran to its end with what `job` asks for."""
    try:
        record = json.loads((folder / CELL_FILE).read_text())
    except (OSError, ValueError):
        return False
    return record.get("finished") is True and _recorded_spec(record.get("spec"), job) == job.spec


def _recorded_spec(spec: Any, job: CellJob) -> Any:
    """A cell's recorded spec with its training config on the fields of `job`'s (a field added to
    acsla since the cell ran counts at its default), so a finished cell stays finished."""
    if job.run != "train" or not isinstance(spec, dict) or not isinstance(spec.get("train"), dict):
        return spec
    return {**spec, "train": {**spec["train"], "config": _on_fields(spec["train"].get("config"), job.train)}}


def _on_fields(config: Any, train: dict[str, Any]) -> Any:
    from acsla.config import to_dict
    from acsla.learning.common import on_fields

    return _json(on_fields(config, train["config"], to_dict(_config_class(train["algorithm"])())))


# --- the driver ------------------------------------------------------------------------------
def run(grid: Grid, out: Path, backend: str = "local", address: str | None = None, workers: int = 2, on_cell: Callable[[Cell, dict], None] | None = None, say: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Run every unfinished cell of `grid` under `out` on `workers` workers of `backend` (a local
    process pool, or Ray: acsla.cluster), then write the summary; returns its rows. A bad backend,
    address or cluster is a ConfigError raised before anything is written."""
    from acsla import cluster
    from acsla.folder_lock import hold

    if workers < 1:
        raise ConfigError("--workers", f"must be >= 1, got {workers}")
    executor = cluster.executor(backend, address, workers)  # None: the local process pool
    try:
        with hold(out, "--out"):  # one sweep per folder
            return _sweep(grid, Path(out).resolve(), workers, executor, on_cell, say)
    finally:
        if executor is not None:
            executor.shutdown(wait=False, cancel_futures=True)


def _sweep(grid: Grid, out: Path, workers: int, executor: Executor | None, on_cell, say) -> list[dict[str, Any]]:
    from acsla.evaluate import _stop_workers, local_pool

    start = time.perf_counter()
    token = uuid.uuid4().hex  # the workers check that they see this file, so their cells land here
    (out / SWEEP_FILE).write_text(json.dumps({"token": token, "grid": grid.source, "cells": [c.name for c in grid.cells]}, indent=1))
    todo = [c for c in grid.cells if not finished(out / c.name, c.job)]
    where = "local worker processes" if executor is None else "Ray workers"
    running = f", {min(workers, len(todo))} at a time on {where}" if todo else ""
    say(f"sweep: {len(grid.cells)} cells, {len(grid.cells) - len(todo)} finished already, {len(todo)} to run{running}")
    if todo:
        pool = executor if executor is not None else local_pool(min(workers, len(todo)))
        with pool:
            futures = {pool.submit(run_cell, c.job, str(out / c.name), token): c for c in todo}
            try:
                for future in as_completed(futures):
                    cell, result = futures[future], future.result()
                    if "error" in result:
                        raise ConfigError(*result["error"])
                    trained = f"trained {result['trained']} steps, " if result["trained"] else ""
                    resumed = f" ({result['episodes'] - result['ran']} were on file)" if result["ran"] < result["episodes"] else ""
                    say(f"cell {cell.name}: {trained}{result['ran']} episodes{resumed} in {result['wall']:.0f} s")
                    if on_cell is not None:
                        on_cell(cell, result)
            except BaseException:  # Ctrl-C, kill, a failed cell: finished cells stand, the workers stop now
                _stop_workers(pool)
                raise
    rows = summary_rows(grid, out)
    write_summary(grid, out, rows)
    say(summary_table(grid, rows))
    say(f"wall time {time.perf_counter() - start:.0f} s; summary in {out / 'summary.csv'} and {out / 'summary.md'}")
    return rows


# --- the summary -----------------------------------------------------------------------------
def cell_rows(cell: Cell, out: Path) -> dict[str, list[dict[str, Any]]]:
    """A cell's episodes on file that its job asks for, by policy (as episodes.csv names it)."""
    from acsla.evaluate import read_rows

    on_file = read_rows(cell.results(out) / "episodes.csv")
    targets, num_auvs = cell.job.scenario["targets"]["count"], cell.job.scenario["team"]["num_auvs"]
    seeds = range(cell.job.seed, cell.job.seed + cell.job.episodes)
    return {p: [r for r in on_file if r["policy"] == p and r["targets"] == targets and r["num_auvs"] == num_auvs and r["seed"] in seeds] for p in flown(cell.job, Path(out).resolve() / cell.name)}


def summary_rows(grid: Grid, out: Path) -> list[dict[str, Any]]:
    """One row per cell and policy: its axes' values, its episodes, and every metric's mean and s.e."""
    from acsla.evaluate import mean_se

    rows = []
    for cell in grid.cells:
        for label, episodes in zip(cell.policies, cell_rows(cell, out).values()):
            row = {"cell": cell.name, **cell.axes, "policy": label, "episodes": len(episodes)}
            for metric in SUMMARY_METRICS:
                row[metric], row[f"{metric}_se"] = mean_se([r[metric] for r in episodes])
            rows.append(row)
    return rows


def summary_table(grid: Grid, rows: list[dict[str, Any]]) -> str:
    axes = list(grid.file.axes)
    head = f"Sweep {Path(grid.source).name} ({grid.file.run}): {len(grid.cells)} cells; mean ± s.e. over each cell's episodes\n\n"
    head += "| " + " | ".join([*axes, "policy", "episodes", "search time (steps)", "accuracy", "hit k_max"]) + " |\n|" + "---|" * (len(axes) + 5) + "\n"
    lines = [
        "| " + " | ".join([*(r[a] for a in axes), r["policy"], str(r["episodes"]), f"{r['search_time']:.1f} ± {r['search_time_se']:.1f}", f"{100 * r['accuracy']:.1f} ± {100 * r['accuracy_se']:.1f}%", f"{100 * r['hit_k_max']:.0f}%"]) + " |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def write_summary(grid: Grid, out: Path, rows: list[dict[str, Any]]) -> None:
    with (out / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["cell"])
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.md").write_text(summary_table(grid, rows))
