"""``penumbra study NAME [options] [--csv FILE] [--json FILE]``: run one
registered study (``bench.studies``), print its table(s) as Markdown to
stdout, and optionally write them as CSV and JSON, each atomically (a
temporary file in the same folder, then renamed). Registered in the CLI by
``add_parser(subparsers)``; ``run(args)`` is the command's body."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import StudyError, StudyOutput, markdown, studies


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "study", help="run a study (methods on small inputs, or two stores compared) and print its table",
        description="Studies that run methods outside the matrix, each printing one Markdown table; "
                    "`penumbra study NAME --help` gives a study's options. The tables the report can make "
                    "from a store alone are report sections instead.")
    sub = p.add_subparsers(dest="study", required=True, metavar="NAME")
    for s in studies().values():
        sp = sub.add_parser(s.name, help=s.help, description=s.description,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        s.arguments(sp)
        sp.add_argument("--csv", metavar="FILE", help="also write the table as CSV (a second table of the "
                                                      "study to FILE's stem + '-ID.csv')")
        sp.add_argument("--json", metavar="FILE", help="also write every table ({id, columns, data}, in order), with the arguments, as JSON")
    p.set_defaults(func=run)
    return p


def _output_file(path: str, option: str) -> Path:
    out = Path(path)
    if out.is_dir():
        raise StudyError(f"{option} {out}: is a folder, not a file")
    if not out.parent.is_dir():
        raise StudyError(f"{option} {out}: no such folder {out.parent}")
    return out


def csv_paths(path: Path, output: StudyOutput) -> list[tuple[Path, str]]:
    """Where ``--csv PATH`` writes each table: the first at PATH, table
    ``ID`` of the others at PATH's stem + ``-ID`` + its suffix."""
    return [(path if i == 0 else path.with_name(f"{path.stem}-{ident}{path.suffix or '.csv'}"), ident)
            for i, (ident, _) in enumerate(output.tables)]


def write_outputs(name: str, args: argparse.Namespace, output: StudyOutput) -> list[Path]:
    from infra.atomic import json_bytes, write_bytes

    written = []
    if args.csv:
        tables = dict(output.tables)
        for path, ident in csv_paths(Path(args.csv), output):
            write_bytes(path, tables[ident].to_csv(index=False).encode())
            written.append(path)
    if args.json:
        given = {k: v for k, v in vars(args).items() if k not in ("func", "command", "study", "csv", "json")}
        doc = {"study": name, "arguments": given, "head": output.head, "foot": output.foot,
               "tables": [{"id": ident, **json.loads(t.to_json(orient="split", index=False))} for ident, t in output.tables]}
        write_bytes(Path(args.json), json_bytes(doc))
        written.append(Path(args.json))
    return written


def run(args: argparse.Namespace) -> int:
    s = studies()[args.study]
    try:
        for option in ("csv", "json"):
            if getattr(args, option):
                _output_file(getattr(args, option), f"--{option}")  # refused before any work
        output = s.run(args)
    except StudyError as exc:
        print(f"penumbra: error: study {s.name}: {exc}", file=sys.stderr)
        return 2
    for line in output.head:
        print(line)
    if output.head:
        print()
    for i, (ident, table) in enumerate(output.tables):
        if i:
            print(f"\n{ident}:\n")
        print(markdown(table), end="")
    if output.foot:
        print()
    for line in output.foot:
        print(line)
    for path in write_outputs(s.name, args, output):
        print(f"penumbra: wrote {path}", file=sys.stderr)
    return output.exit_code
