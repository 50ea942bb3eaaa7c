"""``python -m romsynth.report DIR [--problem FILE]``: write DIR/report.html and report.md."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from romsynth.core.output import FolderRefused, check_owned, check_writable
from romsynth.report.writer import write_report


def main(argv: list[str] | None = None) -> int:
    """Write the report of a certificate folder; exit 0, or 2 when the folder is unusable."""
    parser = argparse.ArgumentParser(prog="python -m romsynth.report", description=__doc__)
    parser.add_argument("folder", help="the certificate folder (DIR/certificate.json)")
    parser.add_argument("--problem", help="the problem file (default: the certificate's)")
    args = parser.parse_args(argv)
    try:
        # only into a folder romsynth owns (exactly its manifest), checked before any work
        check_owned(args.folder, args.folder, "write into")
        check_writable(Path(args.folder) / "figures", args.folder)
    except FolderRefused as exc:
        print(f"romsynth: error: {exc}", file=sys.stderr)
        return 2
    try:
        files = write_report(args.folder, args.problem)
    except FolderRefused as exc:  # changed while the report was built
        print(f"romsynth: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError, TypeError) as exc:
        print(f"romsynth: error: {args.folder}: {exc}", file=sys.stderr)
        return 2
    for name, reason in files.missing:
        print(f"figure {name} not drawn: {reason}")
    for warning in files.warnings:
        print(f"warning: {warning}")
    print(f"written: {files.html} and {files.markdown} ({len(files.figures)} figures)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
