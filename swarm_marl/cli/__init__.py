"""`swarm-marl` command line: play episodes, benchmark the engine, list what ships.

`parser` holds the commands and flags, `commands` runs each one (a library call and its
result drawn with rich); `main` dispatches and turns user errors into one line and an
exit code.
"""

from __future__ import annotations

from collections.abc import Sequence

from rich.markup import escape

from swarm_marl.cli.commands import COMMANDS, console
from swarm_marl.cli.parser import build_parser
from swarm_marl.config import ConfigError
from swarm_marl.files import FileWriteError, describe_file_error
from swarm_marl.selfplay.payoff import PayoffTableError
from swarm_marl.selfplay.state import RunStateError
from swarm_marl.train.checkpoint import CheckpointError
from swarm_marl.train.run_folder import RunFolderError


def _report(kind: str, exc: BaseException) -> None:
    """`kind: message` on one line (one line per problem when there are several).

    Messages quote user text (keys, paths, names), so they are escaped for rich.
    """
    text = str(exc)
    if isinstance(exc, OSError) and not isinstance(exc, FileWriteError):
        text = describe_file_error(exc)  # `file: cause (remedy)`, not `[Errno 28] ...`
    lines = text.splitlines() or [type(exc).__name__]
    if len(lines) == 1:
        console.print(f"[red]{kind}:[/red] {escape(lines[0])}", soft_wrap=True)
        return
    console.print(f"[red]{kind}:[/red]", soft_wrap=True)
    for line in lines:
        console.print(f"  {escape(line)}", soft_wrap=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Run a subcommand. User errors print one line and give exit code 2 (argparse
    errors exit with 2 too); a file that cannot be read or written gives 1."""
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        console.print("interrupted")
        return 130
    except Exception as exc:
        for kind, label, code in REPORTED_ERRORS:
            if isinstance(exc, kind):
                _report(label, exc)
                return code
        raise


REPORTED_ERRORS = (  # (exception, label, exit code), first match wins
    (RunStateError, "run state error", 2),  # a ConfigError: before it
    (ConfigError, "configuration error", 2),
    (PayoffTableError, "payoff table error", 2),
    (CheckpointError, "checkpoint error", 2),
    (RunFolderError, "run folder error", 2),
    (FileWriteError, "write error", 1),
    (OSError, "file error", 1),
)


__all__ = ["REPORTED_ERRORS", "build_parser", "console", "main"]
