"""`naokick`: build, run and inspect the NAO kick co-simulation."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading

from .versions import add_version_argument

# sub-command modules in orchestrator/commands/, in the order `--help` lists them
COMMANDS = ("run", "study", "build", "validate", "plot", "host_env", "bench", "export")
# a module name with "_" is the command with "-" (host_env: `naokick host-env`)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="naokick", description="FMI co-simulation of a kicking NAO: build the FMUs, run the "
                                    "kick from the SSP system description, plot and check the results.")
    add_version_argument(parser)
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"orchestrator.commands.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command. Exit status: 0 done, 1 `validate` found problems, 2 an error (one line
    naming the thing and the value), 128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM)."""
    from fmus.fmu_build.builder import BuildError

    from .errors import UserError
    from .interrupts import Interrupted, raise_on_sigterm

    args = make_parser().parse_args(argv)
    command = f"naokick {args.command}"
    with _handling_sigterm(raise_on_sigterm):
        try:
            status = int(args.handler(args) or 0)
            sys.stdout.flush()                     # here, where a closed pipe is still ours to report
            return status
        except (UserError, BuildError) as error:
            return _fail(command, f"error: {error}", 2)
        except Interrupted as interrupted:
            return _fail(command, str(interrupted), interrupted.exit_status)
        except KeyboardInterrupt:
            return _fail(command, "interrupted by SIGINT", 128 + signal.SIGINT)
        except BrokenPipeError:
            # `naokick ... | head`: the reader of our output went away; stop quietly, as a shell tool does
            _discard_stdout()
            return 128 + signal.SIGPIPE
        except OSError as error:
            where = f"{error.filename}: " if error.filename else ""     # the file the system refused, and why
            return _fail(command, f"error: {where}{error.strerror or error}", 2)


def _fail(command: str, message: str, status: int) -> int:
    one_line = "; ".join(line.strip() for line in message.splitlines() if line.strip())
    print(f"{command}: {one_line}", file=sys.stderr)
    return status


def _discard_stdout() -> None:
    """What is left in stdout's buffer cannot be written; nor may Python's exit try again."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


@contextlib.contextmanager
def _handling_sigterm(handler):
    """SIGTERM raises (interrupts.Interrupted) instead of killing the process outright, unless
    the process ignores it; only the main thread can install a handler."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is signal.SIG_IGN:
        yield
        return
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    raise SystemExit(main())
