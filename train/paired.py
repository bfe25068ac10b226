"""Each policy of an evaluation folder paired on seeds against any one of them (acsla evaluate's
details.md pairs against greedy only): search time minus the reference's, ± s.e., per cell and
pooled over a team size's targets.

    python train/paired.py FOLDER [--reference POLICY]

POLICY is named as in the folder's episodes.csv (a baseline's name or the checkpoint's path).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from acsla.evaluate import REFERENCE, paired, read_rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--reference", default=REFERENCE)
    args = parser.parse_args()
    rows = read_rows(args.folder / "episodes.csv")
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    if args.reference not in policies:
        raise SystemExit(f"{args.folder}/episodes.csv: no rows of {args.reference!r} (policies: {', '.join(policies)})")
    print(paired(rows, policies, args.reference), end="")


if __name__ == "__main__":
    main()
