"""Dispatch ``python -m vlinbt.bench SUBCOMMAND`` to its module (``vlinbt.bench.SUBCOMMANDS``)."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from vlinbt.bench import SUBCOMMANDS
from vlinbt.cli import emit_json
from vlinbt.errors import VlinbtError

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    from vlinbt.outputs import install_safe_streams

    install_safe_streams()  # records carry interpreter text: printed redacted and escaped
    parser = argparse.ArgumentParser(prog="python -m vlinbt.bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    for name, module in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(f"vlinbt.bench.{module}")
        except ModuleNotFoundError as exc:
            if exc.name != f"vlinbt.bench.{module}":
                raise
            continue
        modules[name] = mod
        sp = sub.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0] if mod.__doc__ else None)
        sp.add_argument("--json", type=Path, default=None, help="write the result JSON here")
        mod.add_arguments(sp)
    args = parser.parse_args(argv)
    try:
        result = modules[args.command].run(args)
    except VlinbtError as exc:
        print(f"vlinbt.bench {args.command}: {exc}", file=sys.stderr)
        return 2
    emit_json(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
