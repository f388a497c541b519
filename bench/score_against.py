"""Score `v2f compare --format json` columns against the specialists of another table.

    python -m bench.score_against SPECIALISTS.json NEW.json [NEW.json ...] [--out FILE]

SPECIALISTS.json is a compare table of the same task and seed holding the PPO columns
(PPO on the env reward and at each test weight); each NEW.json's columns are scored
against the best of those PPO columns at each test weight: utility loss max(0, best -
utility), its max and mean, beside raw hypervolume, evaluated policies, env return and
replay share. It lets a new PPO_CCS split be judged against specialists trained once
(a specialist's training does not depend on PPO_CCS's settings), instead of training
all of them again.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def best_specialists(table: dict) -> list[float]:
    """The best PPO column's utility at each test weight."""
    ppo = [c for c in table["columns"] if c["label"].startswith("PPO (")]
    if not ppo:
        raise SystemExit("the specialists' table has no PPO column")
    n = len(table["test_weights"])
    return [max(c["preferences"]["utilities"][k] for c in ppo) for k in range(n)]


def score(column: dict, best: list[float]) -> dict:
    utilities = column["preferences"]["utilities"]
    loss = [max(0.0, b - u) for b, u in zip(best, utilities, strict=True)]
    run = column["runs"][0]
    return {
        "label": column["label"],
        "run": run["run"],
        "seed": run["seed"],
        "utilities": utilities,
        "loss": loss,
        "loss_max": max(loss),
        "loss_mean": sum(loss) / len(loss),
        "raw_hypervolume": column["front"]["raw_hypervolume_mean"],
        "policies": column["front"]["per_run"][0]["policies"],
        "env_return": column["mean"][2] if len(column["mean"]) > 2 else None,
        "replay_share": column["cost"]["replay_share"],
    }


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(prog="python -m bench.score_against", description=__doc__)
    p.add_argument("specialists", type=Path)
    p.add_argument("tables", type=Path, nargs="+")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    reference = json.loads(args.specialists.read_text())
    best = best_specialists(reference)
    rows = []
    for path in args.tables:
        table = json.loads(path.read_text())
        if table["env"] != reference["env"] or table["test_weights"] != reference["test_weights"]:
            raise SystemExit(f"{path} is not on the specialists' task and test weights")
        rows += [score(c, best) for c in table["columns"]]
    for r in rows:
        print(
            f"{r['label'][:40]:40s} seed {r['seed']}  loss max {r['loss_max']:.4f} mean "
            f"{r['loss_mean']:.4f}  raw HV {r['raw_hypervolume'] / 1e6:.2f}M  "
            f"{r['policies']} policies  env return {r['env_return']:.1f}"
        )
    if args.out is not None:
        args.out.write_text(
            json.dumps({"specialists": str(args.specialists), "best": best, "rows": rows}, indent=2)
            + "\n"
        )
    return rows


if __name__ == "__main__":
    main()
