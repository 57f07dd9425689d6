"""Evaluation throughput with the organiser in the loop (= `umevo bench evaluate`)."""

import sys

from server.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["bench", "evaluate", *sys.argv[1:]]))
