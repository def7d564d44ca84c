"""``antid inspect LOG.mcap [--json]``: what a field log holds."""
from __future__ import annotations

import argparse
import json
from datetime import datetime, timezone
from typing import TYPE_CHECKING

from antid_cli import add_command
from antid_cli.progress import progress_bar

if TYPE_CHECKING:
    from fieldlogs import LogInfo


def register(subparsers) -> None:
    p = add_command(subparsers, "inspect", run, help="channels, message counts, rates, duration, gaps, NaN, metadata",
                    description="Describe a field log: channels, message counts, per-signal rates, "
                                "duration, gaps, NaN/inf samples and the antid.test metadata.")
    p.add_argument("log", metavar="LOG.mcap")
    p.add_argument("--json", action="store_true", help="print the description as JSON")


def _table(rows: list[list[str]], header: list[str]) -> list[str]:
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    return ["  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in [header, *rows]]


def format_info(info: LogInfo) -> str:
    """The human-readable description printed by ``antid inspect``."""
    def when(ns: int | None) -> str:
        if ns is None:
            return "-"
        return datetime.fromtimestamp(ns / 1e9, timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f UTC")

    lines = [f"{info.path}: {info.size_bytes / 1e6:.2f} MB, summary {'yes' if info.has_summary else 'no'}, "
             f"chunks {', '.join(info.compression) or 'none'}",
             f"start {when(info.start_ns)}  end {when(info.end_ns)}  duration {info.duration_s:.3f} s",
             "metadata (antid.test): " + (", ".join(f"{k}={v}" for k, v in info.metadata.items()) or "none"),
             "channels:"]
    lines += _table([[c.topic, c.message_encoding, c.schema_name or "-", str(c.message_count)]
                     for c in info.channels], ["topic", "encoding", "schema", "messages"])
    lines.append("signals:")
    lines += _table([[s.selector, str(s.samples), "-" if s.rate_hz is None else f"{s.rate_hz:.6g}", str(s.gaps),
                      f"{s.gap_s:.6g}", str(s.nonfinite)] for s in info.signals],
                    ["selector", "samples", "rate_hz", "gaps", "gap_s", "nan_inf"])
    if info.issues:
        lines.append("issues:")
        lines += [f"  {issue}" for issue in info.issues]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from fieldlogs import inspect_log

    info = inspect_log(args.log, progress=progress_bar())
    print(json.dumps(info.to_dict(), indent=2) if args.json else format_info(info))
    return 0
