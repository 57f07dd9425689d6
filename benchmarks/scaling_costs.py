"""The measured costs the scaling model (`scaling_model.py`) runs on: measure them, and
assemble them into `benchmarks/scaling_costs.json`.

    python benchmarks/scaling_costs.py measure DIR [--repeats 3] [--redis-url URL]
        [--database-url URL]        # run every benchmark into DIR, then assemble; URL names a
                                    # scratch database umevo_..., dropped and made again
    python benchmarks/scaling_costs.py assemble DIR   # only assemble DIR's outputs
    python benchmarks/scaling_costs.py rq [--redis-url URL]   # RQ and worker micro-figures

`measure` runs, `--repeats` times each: `umevo bench evaluate --json`;
`coordinator_cost.py --json` with 2 and 20 jobs per generation, on SQLite and (with
`--database-url`) on Postgres, and with `--verify` (what verifying results costs the
coordinator, as a share of the evaluation); `service_overhead.py --json` with one and two
workers, with two workers at batch size 10, and (with `--database-url`) with two workers on
Postgres; and `rq` (below). Each figure in the JSON is the median over the repeats (the
machine may be shared: a median is robust to one noisy run), with every run's value, the
command and the date of its files, so anyone can re-measure and re-run the model.

`rq`, on a throwaway queue: the round trip of a PING; what submitting one evaluation job
through `RQExecutor` costs the coordinator (wall) and Redis (its CPU, from INFO), for jobs of
50 chromosomes and of 1 (the per-job and per-chromosome parts); what one job costs a real
`UmevoWorker` (in this process, in burst mode) beyond its evaluation: its CPU and wall and
Redis's CPU per job, for 1-chromosome jobs of 2 steps (RQ's bookkeeping, the result's push);
decoding a 50-chromosome job; and computing a paper-size generation's moving-obstacle
trajectory.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
COSTS = REPO / "benchmarks" / "scaling_costs.json"

from benchmarks.emulated_database import fresh_database  # noqa: E402
from benchmarks.scaling_costs_assemble import COMMANDS, assemble  # noqa: E402
from benchmarks.scaling_costs_rq import rq_costs  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    measure = sub.add_parser("measure", help="run every benchmark into DIR, then assemble")
    measure.add_argument("dir", type=Path)
    measure.add_argument("--repeats", type=int, default=3)
    measure.add_argument("--database-url", help="a Postgres URL (its figures are left out without)")
    assemble_ = sub.add_parser("assemble", help="assemble DIR's benchmark outputs")
    assemble_.add_argument("dir", type=Path)
    redis = sub.add_parser("rq", help="RQ, Redis and worker micro-figures (JSON)")
    for p in (measure, assemble_):
        p.add_argument("--out", type=Path, default=COSTS, help=f"default {COSTS.name}")
    for p in (measure, redis):
        p.add_argument(
            "--redis-url",
            default=os.environ.get("UMEVO_TEST_REDIS_URL", "redis://127.0.0.1:6379/0"),
        )
    args = parser.parse_args()
    if args.command == "rq":
        print(json.dumps(rq_costs(args.redis_url)))
        return 0
    if args.command == "measure":
        run_all(args.dir, args.repeats, args.redis_url, args.database_url)
    if not args.dir.is_dir():
        parser.error(f"{args.dir} is not a directory of benchmark outputs; run `measure` first")
    costs = assemble(args.dir)
    args.out.write_text(json.dumps(costs, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


def run_all(out: Path, repeats: int, redis_url: str, database_url: str | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    if database_url is not None:
        fresh_database(database_url)  # a scratch database (umevo_...), dropped and made again
    env = os.environ | {"PYTHONPATH": str(REPO), "UMEVO_TEST_REDIS_URL": redis_url}
    for stem, command in COMMANDS.items():
        if "PG" in command and database_url is None:
            continue
        words = command.replace("PG", database_url or "").split()
        if words[0] == "umevo":
            words = [sys.executable, "-m", "server.cli.main", *words[1:]]
        else:
            words[0] = sys.executable
        if stem.startswith("so_"):
            words += ["--redis-url", redis_url]
        if stem == "rq":
            words += ["--redis-url", redis_url]
        for k in range(1, repeats + 1):
            print(f"{stem} {k}/{repeats}: {command}", flush=True)
            done = subprocess.run(words, cwd=REPO, env=env, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{command} failed:\n{done.stderr[-2000:]}")
            (out / f"{stem}_{k}.json").write_text(done.stdout)


if __name__ == "__main__":
    sys.exit(main())
