"""Give light-dark preference values made before the success link (or by --reuse-value
runs of older code) the search map the pipeline now stores: read V~ as the log-odds of
success on the trees it was trained on (its manifest names them) and search with the
expected return-to-go (pgp_planner.learning.calibration.in_reward_units).

    .venv/bin/python scripts/calibrate_values.py runs/ld/r5/final/pgp_100_s0 ...
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.pipeline import VALUE_FILE, calibrate_value_file
from pgp_planner.learning.prefixes import PrefixTable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", type=Path, nargs="+", help="directories with value.pt")
    args = parser.parse_args()
    for directory in args.models:
        path = directory / VALUE_FILE
        model, meta = load_checkpoint(path)
        if meta["method"] not in ("pgp", "sf_pgp"):
            raise SystemExit(f"{path}: a {meta['method']} value is already in reward units")
        table = PrefixTable.load(Path(meta["data"]["directory"]), int(meta["data"]["trees"]))
        link = calibrate_value_file(path, model, meta, table)
        print(f"{path}: P(success) = sigmoid({link['a']:.3f} V~ + {link['b']:.3f}), "
              f"return-to-go {link['failure_mean']:.1f} .. {link['success_mean']:.1f}")


if __name__ == "__main__":
    main()
