"""Why an evaluation decided cells wrongly: its episodes with a false declaration or a missed
target flown again, and for every such cell the sonar looks that decided it.

    python train/declarations.py FOLDER [--policies NAME ...] [--seeds S ...] [--out FILE]

FOLDER is an `acsla evaluate` results folder (scenario.json, episodes.csv); a policy is named as
its episodes.csv names it (a baseline, or a checkpoint's path). Every episode on file whose
false_declarations > 0 or recall < 1 is flown again (with --seeds: those episodes, wrong cells or
not), on this machine, and must end as its row on file did. Per wrongly decided cell (on the team
map at the end): its looks (how many, how many positive), their slant ranges, their mean p_d and
p_f, and the evidence they carried: the sum over looks of log p_d/p_f (a positive look) or
log (1 - p_d)/(1 - p_f) (a negative one), in nats toward a target. From the prior's log-odds, the
team map's cell stands at that sum unless the ±l_max clamp cut it or a message never arrived.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

METRICS = ("search_time", "false_declarations", "recall")  # a replay must end as its row on file did


def fly(job) -> tuple[dict, object, list]:
    """Job `job` flown as acsla evaluate flies it: its summary, its task at the end, and every
    step's sonar scan."""
    from acsla.evaluate import job_scenario, play
    from acsla.searchers import make_searcher
    from acsla.task import make_env

    env = make_env(job_scenario(job))
    scans: list = []
    summary = play(env, make_searcher(job.policy, np.random.default_rng(job.seed)), job.seed, on_step=lambda: scans.append(env.task.last_scan))
    return summary, env.task, scans


def evidence(scans: list, num_cells: int) -> dict[str, np.ndarray]:
    """Per cell over an episode's scans: looks, positive looks, nearest and farthest slant range,
    mean p_d and p_f, and the summed log-likelihood ratio toward a target (nats)."""
    auv, cell, rng, p_d, p_f, outcome = (np.concatenate([getattr(s, k) for s in scans]) for k in ("auv", "cell", "range", "p_d", "p_f", "outcome"))
    ratio = np.where(outcome, np.log(p_d) - np.log(p_f), np.log1p(-p_d) - np.log1p(-p_f))
    looks = np.bincount(cell, minlength=num_cells)
    seen = np.maximum(looks, 1)
    near, far = np.full(num_cells, np.inf), np.full(num_cells, -np.inf)
    np.minimum.at(near, cell, rng)
    np.maximum.at(far, cell, rng)
    return {"looks": looks, "positives": np.bincount(cell, weights=outcome, minlength=num_cells).astype(int), "near": near, "far": far,
            "p_d": np.bincount(cell, weights=p_d, minlength=num_cells) / seen, "p_f": np.bincount(cell, weights=p_f, minlength=num_cells) / seen,
            "toward_target": np.bincount(cell, weights=ratio, minlength=num_cells)}


def wrong_cells(task) -> list[tuple[int, str]]:
    """The cells the team map decided wrongly at the end: declared targets without one, and
    targets declared empty or left open."""
    from acsla.metrics import team_map

    b = task.scenario.belief
    P = team_map(task.belief.P, task.world.active)
    truth = np.zeros(P.size, bool)
    truth[task.world.target_cells] = True
    false = np.flatnonzero((P > b.p_plus) & ~truth)
    missed = np.flatnonzero(truth & ~(P > b.p_plus))
    return [(int(c), "false declaration") for c in false] + [(int(c), "missed target") for c in missed]


def chosen(rows: list[dict], policies: list[str] | None, seeds: list[int] | None) -> list[dict]:
    """The rows to fly again: the named seeds, else those with a wrong cell; of the named policies."""
    from acsla.config import ConfigError

    on_file = list(dict.fromkeys(r["policy"] for r in rows))
    unknown = [p for p in policies or [] if p not in on_file]
    if unknown:
        raise ConfigError("--policies", f"no rows of {unknown[0]!r} in episodes.csv (policies: {', '.join(on_file)})")
    rows = [r for r in rows if policies is None or r["policy"] in policies]
    if seeds is not None:
        missing = sorted(set(seeds) - {r["seed"] for r in rows})
        if missing:
            raise ConfigError("--seeds", f"no episode of seed {missing[0]} on file for these policies")
        return [r for r in rows if r["seed"] in seeds]
    return [r for r in rows if r["false_declarations"] > 0 or r["recall"] < 1]


def report(folder: Path, policies: list[str] | None = None, seeds: list[int] | None = None) -> str:
    """The markdown report of the folder's chosen episodes (see the module doc)."""
    from acsla.belief import log_odds
    from acsla.evaluate import Job, folder_scenario, read_rows

    data = folder_scenario(folder)
    rows = chosen(read_rows(Path(folder) / "episodes.csv"), policies, seeds)
    lines = [f"{len(rows)} episodes of {folder} flown again.", "",
             "| policy | seed | cell (x, y) m | what | looks | positive | slant range, m | mean p_d / p_f | evidence toward a target, nats | prior, threshold (log-odds toward a target) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        job = Job(data, row["policy"], row["targets"], row["num_auvs"], row["seed"])
        summary, task, scans = fly(job)
        differ = [k for k in METRICS if not np.isclose(summary[k], row[k])]
        if differ:
            lines.append(f"| {row['policy']} | {row['seed']} | flown again, it ended otherwise than on file ({', '.join(f'{k} {summary[k]:g} against {row[k]:g}' for k in differ)}): another machine's bits? | | | | | | | |")
            continue
        b = task.scenario.belief
        prior, threshold = 0.0 - float(log_odds(b.prior)), 0.0 - float(log_odds(b.p_plus))
        cells = wrong_cells(task)
        if not cells:
            lines.append(f"| {row['policy']} | {row['seed']} | no cell decided wrongly | | | | | | | |")
            continue
        e = evidence(scans, task.num_cells)
        for c, what in cells:
            x, y = task.world.sonar.cell_xy[c]
            looked = f"{e['near'][c]:.1f}–{e['far'][c]:.1f} | {e['p_d'][c]:.2f} / {e['p_f'][c]:.2f}" if e["looks"][c] else "never seen | –"
            lines.append(f"| {row['policy']} | {row['seed']} | ({x:.1f}, {y:.1f}) | {what} | {e['looks'][c]} | {e['positives'][c]} | {looked} | {e['toward_target'][c]:+.2f} | {prior:+.2f}, {threshold:+.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from acsla.config import ConfigError

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="an acsla evaluate results folder")
    parser.add_argument("--policies", nargs="+", default=None, help="only these policies (as episodes.csv names them)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="fly these episodes, wrong cells or not")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args(argv)
    try:
        if not (args.folder / "episodes.csv").exists():
            raise ConfigError("folder", f"{args.folder}: no episodes.csv (not an acsla evaluate results folder)")
        text = report(args.folder, args.policies, args.seeds)
    except ConfigError as err:
        print(f"acsla: error: {err}", file=sys.stderr)
        return 2
    if args.out is not None:
        args.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
