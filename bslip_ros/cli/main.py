"""Entry point of the ``bslip`` console script.

Each sub-command lives in its own module that exposes ``register(subparsers)``; the module
adds its parser and sets ``func`` (a callable taking the parsed namespace and returning an
exit status). Bad arguments exit with status 2 and one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Modules that contribute sub-commands, in the order they appear in ``bslip --help``.
SUBCOMMAND_MODULES = (
    "bslip_ros.cli.core_commands",  # solve, stability, table1, bench
    "bslip_ros.cli.figure_commands",  # map, gait, energy
    "bslip_ros.cli.bag_commands",  # replay, analyze-bag, bag-reindex
    "bslip_ros.cli.analysis_commands",  # continue, ranges, veer, predict
    "bslip_ros.cli.robustness_commands",  # robustness
    "bslip_ros.cli.live_command",  # live
)


from bslip_ros.cli.errors import UsageError  # noqa: E402  (re-exported for sub-commands)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (no usage dump) and status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="bslip",
        description="3D bipedal SLIP walker (Maus & Seyfarth, 'Walking in circles').",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a sub-command still being written
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a refused option (2, message already printed)
        return int(exc.code or 0)
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"bslip {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bslip {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `bslip ... | head -1`: the reader left; no traceback
        _silence_stdout()
        return 141  # 128 + SIGPIPE, as a shell reports a pipe writer killed by it


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
