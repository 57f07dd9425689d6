"""Bare simulator throughput: `python benchmarks/bench_sim.py [--json]` (= `umevo bench sim`)."""

import sys

from server.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["bench", "sim", *sys.argv[1:]]))
