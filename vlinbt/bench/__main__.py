"""Dispatch ``python -m vlinbt.bench SUBCOMMAND`` to ``vlinbt.bench.<SUBCOMMAND>``."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from vlinbt.bench import SUBCOMMANDS
from vlinbt.errors import VlinbtError
from vlinbt.outputs import redact, write_text_atomic


def main(argv: list[str] | None = None) -> int:
    from vlinbt.outputs import install_safe_streams

    install_safe_streams()  # records carry interpreter text: printed redacted and escaped
    parser = argparse.ArgumentParser(prog="python -m vlinbt.bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"vlinbt.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"vlinbt.bench.{name}":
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
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if args.json is not None:
        write_text_atomic(args.json, redact(text) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
