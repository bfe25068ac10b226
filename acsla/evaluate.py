"""Evaluation the way the paper measures it (SPEC §8): many seeded episodes per policy, target count
and team size; per-episode metrics, a Table-1 layout, entropy curves and a final team map.

Episode e of every configuration uses seed `seed + e`, so every policy meets the same target
layouts. Episodes run in worker processes (one MuJoCo world per configuration and worker); rows
are appended to `episodes.csv` as they finish, and a rerun with the same output folder skips the
episodes already there, so a long job can be resumed. The entropy curves and final maps go into
one `curves.npz` per folder (acsla/curves.py).
"""
from __future__ import annotations

import copy
import csv
import json
import math
import multiprocessing
import os
import re
import signal
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from acsla.config import ConfigError, differences
from acsla.curves import STAGING, Curves, consolidate, stage
from acsla.policies import OWN_FIELDS
from acsla.scenario import ROUTE_FIELDS, as_recorded, with_defaults

SWEPT = (("team", "num_auvs"), ("targets", "count"))  # set per episode (KEY), not per folder
METRICS = ("search_time", "hit_k_max", "steps_to_all_targets", "accuracy", "exact", "recall", "false_declarations", "collisions", "final_entropy")
KEY = ("policy", "targets", "num_auvs", "seed")


@dataclass(frozen=True)
class Job:
    scenario: dict[str, Any]  # a Scenario as plain data (picklable, rebuilt in the worker)
    policy: str
    targets: int
    num_auvs: int
    seed: int

    @property
    def key(self) -> tuple:
        return (self.policy, self.targets, self.num_auvs, self.seed)


_ENVS: dict[tuple, Any] = {}  # per worker: one environment per configuration


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the episodes in flight too: shutdown() alone lets each worker finish its episode first
    (ProcessPoolExecutor's own terminate_workers() arrives with Python 3.14)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # noqa: SLF001 (shutdown forgets them)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def local_pool(workers: int) -> ProcessPoolExecutor:
    """Worker processes for episodes, forked whatever the default start method: importing torchrl
    switches it to spawn, whose workers import everything again (the demo evaluates right after
    training). A process connected to Ray (`acsla bench ray`, a sweep beside a cluster) spawns
    them instead: after a fork of its gRPC threads, fork support or not, its next call to Ray's GCS
    could hang for ever (seen in the test suite, in ray.cluster_resources())."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn" if _ray_connected() else "fork"), initializer=_worker_init)


def _ray_connected() -> bool:
    ray = sys.modules.get("ray")  # never imported here: a process without it has no connection
    return ray is not None and getattr(ray, "is_initialized", lambda: False)()


def _worker_init() -> None:
    # A forked worker inherits the CLI's SIGTERM handler, whose SystemExit the pool would catch
    # and report as the episode's error, leaving the worker waiting for the next job
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # torch is a dependency, but evaluation does not need it
        pass


def check_distinct(**lists: list) -> None:
    """Refuse a value listed twice in --policy, --targets or --num-auvs: its jobs would share one
    key, so both would run and write rows, and the cell would count its episodes twice."""
    for option, values in lists.items():
        twice = sorted({str(v) for v in values if values.count(v) > 1})
        if twice:
            raise ConfigError(f"--{option.replace('_', '-')}", f"listed more than once: {', '.join(twice)}")


def play(env, policy, seed: int, on_step: Callable[[], None] | None = None) -> dict[str, float]:
    """One episode of `policy` in a dm_env made by acsla.make_env, from the episode `seed` names;
    `on_step` (if given) looks at the task after every step."""
    task = env.task
    task.reseed(seed)
    step = env.reset()
    policy.reset(task)
    while not step.last():
        step = env.step(policy.act(task.view(step.observation)))
        if on_step is not None:
            on_step()
    return task.episode_summary()


def run_episode(job: Job, keep_map: bool = False) -> dict[str, Any]:
    """One seeded episode; returns its metrics, its entropy curve and, if asked, the final team map."""
    from acsla.metrics import team_map
    from acsla.searchers import make_searcher, own_overrides
    from acsla.task import make_env

    config = (json.dumps(job.scenario, sort_keys=True), job.targets, job.num_auvs, tuple(own_overrides(job.policy).items()))
    env = _ENVS.get(config)
    if env is None:
        env = _ENVS[config] = make_env(job_scenario(job))
    task = env.task
    row: dict[str, Any] = dict(zip(KEY, job.key))
    row["fusion"] = task.scenario.fusion.mode
    row.update(play(env, make_searcher(job.policy, np.random.default_rng(job.seed)), job.seed))
    out = {"row": row, "entropy": np.asarray(task.metrics.entropy, dtype=np.float32)}
    if keep_map:
        out["team_map"] = team_map(task.belief.P, task.world.active).reshape(task.scenario.region.cells[::-1])
        out["targets"] = task.world.target_cells.copy()
    return out


def job_scenario(job: Job):
    """The job's scenario with its target count and team size, and the fields its policy brings
    (searchers.own_overrides), validated again."""
    from acsla.config import apply_overrides, build
    from acsla.scenario import Scenario
    from acsla.searchers import own_overrides

    data = apply_overrides(copy.deepcopy(job.scenario), Scenario, {"targets.count": job.targets, "team.num_auvs": job.num_auvs, **own_overrides(job.policy)})
    return build(Scenario, data)


def curve_name(policy: str, targets: int, num_auvs: int, seed: int) -> str:
    """File stem of an episode's curve (a checkpoint path becomes a plain name)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", policy) + f"_t{targets}_n{num_auvs}_s{seed}"


def _portable(data: dict[str, Any]) -> dict[str, Any]:
    """The scenario as JSON data, with a shipped heightmap named assets/... and one inside the
    checkout relative to it (so a results folder resumes from another clone or an installed wheel)."""
    from acsla.paths import ASSETS, ROOT

    data = json.loads(json.dumps(data))
    path = Path(data["seabed"]["heightmap"])
    if path.is_relative_to(ASSETS):
        data["seabed"]["heightmap"] = str(Path("assets") / path.relative_to(ASSETS))
    elif path.is_relative_to(ROOT):
        data["seabed"]["heightmap"] = str(path.relative_to(ROOT))
    return data


def folder_scenario(folder: Path) -> dict[str, Any]:
    """The scenario a results folder's episodes ran (its scenario.json), as data to rebuild it
    from: in today's terms (as_recorded, with_defaults) and its heightmap found again where
    _portable named it (assets/... or inside the checkout). The swept fields stay as recorded:
    a job sets them per episode."""
    from acsla.paths import ASSETS, ROOT

    stamp = Path(folder) / "scenario.json"
    try:
        data = json.loads(stamp.read_text())
    except (OSError, ValueError) as err:
        raise ConfigError("folder", f"{stamp}: not a results folder's scenario ({err})") from None
    data = with_defaults(as_recorded(data))
    path = Path(data["seabed"]["heightmap"])
    if not path.is_absolute():
        shipped = path.parts[0] == "assets"
        data["seabed"] = {**data["seabed"], "heightmap": str(ASSETS.joinpath(*path.parts[1:]) if shipped else ROOT / path)}
    return data


def recorded_scenario(data: dict[str, Any], num_auvs: list[int], targets: list[int]) -> dict[str, Any]:
    """The scenario as a folder's episodes ran it: every field as given, and the team sizes and
    target counts that ran (one value, or the sorted list when the folder holds several)."""
    stamp = _portable(data)
    for (section, name), ran in zip(SWEPT, (sorted(set(num_auvs)), sorted(set(targets)))):
        stamp[section][name] = ran[0] if len(ran) == 1 else ran
    return stamp


def same_setup(a: dict[str, Any], b: dict[str, Any], ran: set[str] | None = None) -> bool:
    """Two recorded scenarios equal but for the swept fields, whose values every row carries, and,
    given the policies `ran` that a folder's rows hold, the fields of planners that never ran there."""
    return not setup_differences(a, b, ran)


def setup_differences(a: dict[str, Any], b: dict[str, Any], ran: set[str] | None = None) -> list[str]:
    """The dotted fields in which two recorded scenarios differ, as same_setup compares them (so
    that a refused resume can name them). The route fields are each trained policy's own; the lane
    plan's planners fields count while a route policy's rows are there, lawnmower or not."""
    from acsla.lanes import ROUTE_PLANNER_FIELDS
    from acsla.searchers import reads_route

    a, b = with_defaults(as_recorded(a)), with_defaults(as_recorded(b))
    # The lawnmower's endgame planner (planners.lawnmower_endgame) reads its own fields in its rows.
    endgames = {d["planners"]["lawnmower_endgame"] for d in (a, b)} if ran is not None and "lawnmower" in ran else set()
    unused = [name for planner, own in OWN_FIELDS.items() if ran is not None and planner not in ran | endgames for name in own]
    if ran is not None and any(reads_route(p) for p in ran):  # a route policy's input is the lane plan
        unused = [name for name in unused if name not in ROUTE_PLANNER_FIELDS]
    for section, name in [*SWEPT, *(("planners", n) for n in unused), *(("observation", n) for n in ROUTE_FIELDS)]:
        for d in (a, b):
            d.get(section, {}).pop(name, None)
    return differences(a, b)


def policies_on_file(path: Path) -> set[str]:
    """The policies a folder's episodes.csv holds rows of (a torn last row still names one)."""
    if not path.exists():
        return set()
    with path.open() as f:
        return {r["policy"] for r in csv.DictReader(f) if r.get("policy")}


def read_rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with path.open() as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("targets", "num_auvs", "seed"):
            r[k] = int(r[k])
        for k in METRICS:
            r[k] = float(r[k])
    return rows


def _drop_torn_row(path: Path) -> None:
    """Cut a last row that a kill left half-written (every complete row ends with a newline)."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def evaluate(
    scenario,
    policies: list[str],
    targets: list[int],
    num_auvs: list[int],
    episodes: int,
    seed: int,
    out: Path,
    workers: int = 2,
    progress: bool = True,
    on_row: Callable[[dict], None] | None = None,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Run every (policy, targets, team size, episode) not already in `out/episodes.csv`, on a
    local pool of `workers` processes or on `executor` (acsla.cluster's Ray workers), which
    this call shuts down."""
    from tqdm import tqdm

    check_distinct(policy=policies, targets=targets, num_auvs=num_auvs)
    out.mkdir(parents=True, exist_ok=True)
    # Resuming is only meaningful with the same scenario: refuse to mix results.
    data = scenario.to_dict()
    stamp = out / "scenario.json"
    csv_path = out / "episodes.csv"
    differ = setup_differences(json.loads(stamp.read_text()), recorded_scenario(data, num_auvs, targets), policies_on_file(csv_path)) if stamp.exists() else []
    if differ:
        shown = ", ".join(differ[:4]) + (f" and {len(differ) - 4} more" if len(differ) > 4 else "")
        raise ConfigError("--out", f"{out} holds results of a different scenario ({shown} differ; see {stamp}); use another folder")
    (out / STAGING).mkdir(exist_ok=True)
    _drop_torn_row(csv_path)
    on_file = read_rows(csv_path)
    done = {tuple(r[k] for k in KEY) for r in on_file}
    ran = recorded_scenario(data, [*num_auvs, *(r["num_auvs"] for r in on_file)], [*targets, *(r["targets"] for r in on_file)])
    stamp.write_text(json.dumps(ran, indent=1, sort_keys=True))
    # Episode-major order: a long run stopped at any point leaves every cell with about the same
    # number of episodes, so its partial table is already fair.
    jobs = [Job(data, p, t, n, seed + e) for e in range(episodes) for p in policies for t in targets for n in num_auvs]
    todo = [j for j in jobs if j.key not in done]
    fields = [*KEY, "fusion", *METRICS]
    # A run killed right after it created the file leaves it empty: it still needs its header.
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    pool = executor if executor is not None else local_pool(workers)
    with csv_path.open("a", newline="") as f, pool:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if new_file:
            writer.writeheader()
            f.flush()
        futures = {pool.submit(run_episode, j, j.seed == seed): j for j in todo}
        try:
            for future in tqdm(as_completed(futures), total=len(futures), desc="episodes", disable=not progress):
                job = futures[future]
                result = future.result()
                # Curves first, then the row: a row on file always has its curve.
                stage(out, curve_name(job.policy, job.targets, job.num_auvs, job.seed), result["entropy"], result.get("team_map"), result.get("targets"))
                writer.writerow(result["row"])
                f.flush()
                if on_row is not None:
                    on_row(result["row"])
        except BaseException:  # Ctrl-C, kill, a failed episode: the rows on file stand, the workers stop now
            _stop_workers(pool)
            raise
    consolidate(out)  # this run's curves (and any a killed run left staged) into curves.npz
    wanted = {j.key for j in jobs}
    return [r for r in read_rows(csv_path) if tuple(r[k] for k in KEY) in wanted]


# --- reporting ---------------------------------------------------------------------------------
def mean_se(values: list[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if not math.isnan(x)], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0


def table1(rows: list[dict[str, Any]], policies: list[str], num_auvs: int) -> str:
    """Mean search time ± s.e. (accuracy % ± s.e.), one row per target count, one column per policy."""
    targets = sorted({r["targets"] for r in rows if r["num_auvs"] == num_auvs})
    head = "| targets | " + " | ".join(policies) + " |\n|---|" + "---|" * len(policies) + "\n"
    lines = []
    for t in targets:
        cells = []
        for p in policies:
            sel = [r for r in rows if r["policy"] == p and r["targets"] == t and r["num_auvs"] == num_auvs]
            if not sel:
                cells.append("–")
                continue
            st, st_se = mean_se([r["search_time"] for r in sel])
            acc, acc_se = mean_se([100 * r["accuracy"] for r in sel])
            cells.append(f"{st:.0f} ± {st_se:.0f} ({acc:.1f} ± {acc_se:.1f}%)")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def details(rows: list[dict[str, Any]], policies: list[str]) -> str:
    """Every metric's mean per configuration; steps to all targets is the mean over the episodes
    in which every target was declared (their count is in the column before)."""
    configs = sorted({(r["num_auvs"], r["targets"]) for r in rows})
    head = "| AUVs | targets | policy | episodes | search time | hit k_max | all targets declared | steps to all targets | accuracy | exact set | recall | false decl. | collisions |\n|" + "---|" * 13 + "\n"
    lines = []
    for n, t in configs:
        for p in policies:
            sel = [r for r in rows if r["policy"] == p and r["targets"] == t and r["num_auvs"] == n]
            if not sel:
                continue
            m = {k: mean_se([r[k] for r in sel])[0] for k in METRICS}
            found = sum(not math.isnan(r["steps_to_all_targets"]) for r in sel)
            lines.append(
                f"| {n} | {t} | {p} | {len(sel)} | {m['search_time']:.0f} | {100 * m['hit_k_max']:.0f}% | {found}/{len(sel)} | {m['steps_to_all_targets']:.0f} | "
                f"{100 * m['accuracy']:.1f}% | {100 * m['exact']:.1f}% | {100 * m['recall']:.1f}% | {m['false_declarations']:.2f} | {m['collisions']:.1f} |"
            )
    return head + "\n".join(lines) + "\n"


REFERENCE = "greedy"  # the strong baseline every other policy is paired against in details.md


def paired(rows: list[dict[str, Any]], policies: list[str], reference: str = REFERENCE) -> str:
    """Each policy's search time minus the reference's on the same seeds. Episode e of every cell
    has the same target layout, so the difference cancels most of the layouts' spread, and its
    s.e. is what decides whether two close policies differ. "all" pools a team size's targets."""
    base = {(r["num_auvs"], r["targets"], r["seed"]): r["search_time"] for r in rows if r["policy"] == reference}
    configs = sorted({(r["num_auvs"], r["targets"]) for r in rows})

    def line(n: int, t: int | str, p: str, diff: list[float]) -> str:
        mean, se = mean_se(diff)
        return f"| {n} | {t} | {p} | {len(diff)} | {mean:+.1f} ± {se:.1f} | {100 * np.mean(np.asarray(diff) < 0):.0f}% |"

    lines = []
    for p in (p for p in policies if p != reference):
        for n in sorted({n for n, _ in configs}):
            pooled, cells = [], 0
            for t in (t for m, t in configs if m == n):
                diff = [r["search_time"] - base[(n, t, r["seed"])] for r in rows if (r["policy"], r["num_auvs"], r["targets"]) == (p, n, t) and (n, t, r["seed"]) in base]
                if diff:
                    lines.append(line(n, t, p, diff))
                    pooled, cells = pooled + diff, cells + 1
            if cells > 1:
                lines.append(line(n, "all", p, pooled))
    if not lines:
        return ""
    head = f"| AUVs | targets | policy | paired episodes | search time minus {reference}'s | faster than {reference} in |\n|" + "---|" * 6 + "\n"
    return head + "\n".join(lines) + "\n"


def entropy_curves(out: Path, rows: list[dict[str, Any]], k_max: int) -> dict[tuple, np.ndarray]:
    """Mean team entropy per step per (policy, targets, AUVs); a finished episode keeps its last value."""
    groups: dict[tuple, list[np.ndarray]] = {}
    stored = Curves(out)
    for r in rows:
        curve = stored.entropy(curve_name(r["policy"], r["targets"], r["num_auvs"], r["seed"]))
        if curve is None:
            continue
        padded = np.full(k_max, curve[-1] if curve.size else np.nan)
        padded[: curve.size] = curve[:k_max]
        groups.setdefault((r["policy"], r["targets"], r["num_auvs"]), []).append(padded)
    return {k: np.mean(v, axis=0) for k, v in groups.items()}


def policy_label(name: str) -> str:
    """A table column's name: the baseline's, or ACSLA-<algorithm> for a checkpoint."""
    if not name.endswith(".pt"):
        return name
    from acsla.learning.checkpoint import load_checkpoint

    return f"ACSLA-{load_checkpoint(name)['algorithm'].upper()}"


def policy_labels(names: list[str]) -> list[str]:
    """Column names, one per policy: two checkpoints of one algorithm get their file names added
    (else their rows would be merged into one column)."""
    labels = [policy_label(n) for n in names]
    return [f"{label} ({Path(n).stem})" if labels.count(label) > 1 else label for n, label in zip(names, labels)]


def report(out: Path, rows: list[dict[str, Any]], scenario, policies: list[str], targets: list[int], num_auvs: list[int], episodes: int, seed: int) -> str:
    """Write table1.md, details.md and the plots for an evaluation; returns the Table-1 text."""
    from acsla.plots import entropy_plot, team_map_plot

    curves = entropy_curves(out, rows, scenario.episode.k_max)
    labels = policy_labels(policies)
    relabel = lambda rs: [{**r, "policy": labels[policies.index(r["policy"])]} if r["policy"] in policies else r for r in rs]  # noqa: E731
    shown = relabel(rows)
    text = "\n".join(f"### {n} AUVs, fusion {scenario.fusion.mode}: mean search time ± s.e. (accuracy ± s.e.), {episodes} episodes per cell\n\n" + table1(shown, labels, n) for n in num_auvs)
    (out / "table1.md").write_text(text)
    comparison = paired(shown, labels)
    (out / "details.md").write_text(details(shown, labels) + (f"\nPaired on seeds (negative: faster than {REFERENCE}):\n\n" + comparison if comparison else ""))
    named = {(labels[policies.index(k[0])], *k[1:]): v for k, v in curves.items() if k[0] in policies}
    first = num_auvs[0]
    plots = [(out / "entropy.png", {k: v for k, v in named.items() if k[2] == first}, "targets", f"Team-map entropy, {first} AUVs (mean of {episodes} episodes)")]
    if len(num_auvs) > 1:
        plots.append((out / "entropy_by_team_size.png", {k: v for k, v in named.items() if k[1] == targets[0]}, "num_auvs", f"Team-map entropy by team size, {targets[0]} targets"))
    for path, shown_curves, by, title in plots:
        if shown_curves:
            entropy_plot(shown_curves, path, by, title)
        else:  # rows copied without their curves.npz, say: the tables stand, the plot cannot be drawn
            text += f"\n\n({path.name} not drawn: {out} holds no entropy curves for these episodes)"
    maps = {}
    stored = Curves(out)
    for p, label in zip(policies, labels):
        kept = stored.final_map(curve_name(p, targets[0], first, seed))
        if kept is not None:
            maps[label] = kept
    if maps:
        team_map_plot(maps, out / "final_map.png", scenario.region.cell_size)
    return text
