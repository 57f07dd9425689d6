"""`umevo`: the command line. Each subcommand is a thin layer over one library call."""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_settings import SettingsError

from server.cli.compute import YES_HELP, NeedsConfirmation
from server.cli.remote import add_remote_commands
from server.cli.service import add_service_commands
from server.cli.study import add_study_command
from server.cli.tokens import add_token_commands
from server.cli.worker_tokens import add_worker_token_commands
from server.specs import SpecError, describe_validation_errors


def _bench(args: argparse.Namespace) -> int:
    from server.cli.bench import bench_evaluate, bench_sim

    if args.what == "sim":
        figures = bench_sim(args.individuals, args.copies, args.steps, args.repeats, args.kernel)
    else:
        figures = bench_evaluate(
            args.individuals, args.copies, args.steps, args.repeats, args.kernel
        )
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            shown = f"{value:,.3f}" if isinstance(value, float) else str(value)
            print(f"{key:>20}  {shown}")
    return 0


def _figures(args: argparse.Namespace) -> int:
    from core.render.figures import docs_figure_bytes

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, data in docs_figure_bytes().items():
        (out / name).write_bytes(data)
        print(f"wrote {out / name}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from server.cli.evolve import run_spec_file

    return run_spec_file(
        Path(args.spec),
        out_dir=Path(args.out),
        as_json=args.json,
        workers=args.workers,
        yes=args.yes,
        command=args.command,
    )


def _version() -> str:
    try:
        return version("umevo")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed; pip install -e .)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="umevo",
        description="Evolve utility-manifold behavioural organisers for a simulated Khepera.",
    )
    parser.add_argument(
        "--version", action="version", version=f"umevo {_version()}", help="print the version"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = sub.add_parser("bench", help="measure simulator or evaluation throughput")
    bench.add_argument(
        "what",
        choices=["sim", "evaluate"],
        help="sim: the bare simulator; evaluate: a generation with the organiser in the loop",
    )
    bench.add_argument(
        "--individuals", type=int, default=100, help="individuals (default %(default)s)"
    )
    bench.add_argument(
        "--copies", type=int, default=5, help="robots per individual (default %(default)s)"
    )
    bench.add_argument(
        "--steps", type=int, default=2000, help="time steps per robot (default %(default)s)"
    )
    bench.add_argument(
        "--repeats", type=int, default=3, help="timed repeats, the best kept (default %(default)s)"
    )
    bench.add_argument(
        "--kernel",
        type=int,
        choices=[1, 2],
        default=2,
        help="evaluate: the rollout kernel (evaluation.kernel); sim: 2 runs each episode in "
        "one compiled call, 1 steps it from Python (default %(default)s)",
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.set_defaults(handler=_bench)

    figures = sub.add_parser("figures", help="draw the arena, robot and step-response PNGs")
    figures.add_argument(
        "--out", default="docs/figures", help="folder for the PNGs (default %(default)s)"
    )
    figures.set_defaults(handler=_figures)

    run = sub.add_parser("run", help="run one experiment in this process, no server")
    run.add_argument("spec", help="experiment spec, YAML or JSON")
    run.add_argument("--out", default="out", help="folder for the best individual's PNGs")
    run.add_argument("--json", action="store_true", help="print one JSON summary object")
    run.add_argument(
        "--workers", type=int, help="local evaluation processes (default UMEVO_WORKERS)"
    )
    run.add_argument("--yes", action="store_true", help=YES_HELP)
    run.set_defaults(handler=_run)

    demo = sub.add_parser("demo", help="a small real experiment end to end (examples/demo.yaml)")
    demo.add_argument("--out", default="out/demo", help="folder for the PNGs (default %(default)s)")
    demo.set_defaults(
        handler=lambda a: _run(
            argparse.Namespace(
                spec=_demo_spec(), out=a.out, json=False, workers=None, yes=True, command="demo"
            )
        )
    )
    add_service_commands(sub)
    add_remote_commands(sub)
    add_study_command(sub)
    add_token_commands(sub)
    add_worker_token_commands(sub)
    return parser


def _invalid(error: ValidationError) -> str:
    """A validation error other than a spec's (the settings'), in the spec errors' words."""
    errors: list[dict[str, Any]] = [dict(e) for e in error.errors()]
    if error.title == "Settings":  # name the environment variable a user sets
        for e in errors:
            loc: tuple[Any, ...] = tuple(e.get("loc", ()))
            e["loc"] = (f"UMEVO_{str(loc[0]).upper()}", *loc[1:]) if loc else loc
    items = describe_validation_errors(errors)
    lines = ["the UMEVO_* settings are invalid:" if error.title == "Settings" else "invalid input:"]
    lines += [f"  {item.message}" for item in items]
    return "\n".join(lines)


def _unparsable_setting(error: SettingsError) -> str:
    """pydantic-settings reads list settings (UMEVO_CORS_ORIGINS) as JSON; say so."""
    found = re.search(r'field "(\w+)"', str(error))
    name = f"UMEVO_{found.group(1).upper()}" if found else "a UMEVO_* list setting"
    return (
        f"the UMEVO_* settings are invalid:\n  {name} is not a JSON list; give it as JSON, "
        f"e.g. {name}='[\"https://lab.example\"]'"
    )


def _demo_spec() -> str:
    return str(Path(__file__).resolve().parents[2] / "examples" / "demo.yaml")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args))
    except SpecError as error:
        print(f"umevo: {error.render()}", file=sys.stderr)
        return 2
    except NeedsConfirmation as error:
        print(f"umevo: {error}", file=sys.stderr)
        return error.exit_code
    except ValidationError as error:
        print(f"umevo: {_invalid(error)}", file=sys.stderr)
        return 2
    except SettingsError as error:  # a list setting that is not JSON
        print(f"umevo: {_unparsable_setting(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("umevo: interrupted", file=sys.stderr)
        return 130
    except (OSError, ValueError) as error:  # a missing file, a folder, no permission, ...
        print(f"umevo: {error}\nTry 'umevo {args.command} --help'.", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
