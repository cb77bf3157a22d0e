"""The ``penumbra`` command line: the parser, made of one sub-parser per
command module (``cli.commands``), and the one place that turns errors into
one line and an exit code (2: bad input; 1: the work failed, a method's
non-finite output, out of memory; 3: Mitsuba cannot load its variant;
130: interrupted)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys

from infra.interrupt import interrupted

from .commands import modules
from .common import CliError, MethodFailure


def build_parser(commands: dict | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="penumbra",
        description="Soft shadows from linear lights: run shadow methods on scene files and compare them.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in (commands or modules()).values():
        command.add_parser(sub)
    return parser


def _shortened(text: str, most: int = 300) -> str:
    return text if len(text) <= most else text[:most - 3] + "..."


def main(argv: list[str] | None = None) -> int:
    from methods.interface import ParameterError
    from methods.limits import LimitError, out_of_memory
    from methods.mitsuba_backend import BackendError, check_variant
    from methods.scene_file import outside_meshes
    from methods.scene import SceneError

    from bench.executors import ExecutorError
    from bench.matrix import MatrixError
    from results.store import StoreError

    commands = modules()
    try:
        args = build_parser(commands).parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2): argparse has printed it
        return exc.code if isinstance(exc.code, int) else 2
    try:
        command = commands[args.command]
        if getattr(command, "MITSUBA", False):
            check_variant()  # an unsupported PENUMBRA_MI_VARIANT is refused before any work (exit 3)
        with outside_meshes(getattr(args, "allow_outside_meshes", False)):
            return args.func(args)
    except (CliError, SceneError, ParameterError, MatrixError, StoreError, ExecutorError, LimitError) as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:  # the command and its settings, as typed (exit 1: the work failed, the input was valid)
        typed = " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
        print(f"penumbra: error: {out_of_memory('penumbra ' + _shortened(typed))}", file=sys.stderr)
        return 1
    except MethodFailure as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # the reader of the output went away (`penumbra methods | head`): what it read was all it wanted. Python
        # would report the pipe again when it flushes stdout at exit, so stdout goes to /dev/null first
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        # a folder that turned unwritable, a full disk, a file where a folder was expected, ...
        where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 else "") if exc.filename else ""
        print(f"penumbra: error: {where + ': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except json.JSONDecodeError as exc:
        print(f"penumbra: error: not valid JSON ({exc})", file=sys.stderr)
        return 2
    except UnicodeDecodeError as exc:
        print(f"penumbra: error: not valid UTF-8 ({exc})", file=sys.stderr)
        return 2
    except BackendError as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        return _interrupted(commands[args.command])
    except RuntimeError as exc:
        if not interrupted(exc):
            raise
        return _interrupted(commands[args.command])  # Ctrl-C while Dr.Jit traced a loop


def _interrupted(command) -> int:
    kept = getattr(command, "INTERRUPTED", "finished results are kept")  # run: every finished cell
    print(f"penumbra: interrupted ({kept})", file=sys.stderr)
    return 130


if __name__ == "__main__":
    sys.exit(main())
