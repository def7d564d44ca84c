"""fieldlogs: the MCAP field-log format of antenna servo tests (shared/fieldlogs-format.md).

Read any variant (JSON SampleBlock / Sample, ROS 2 Float64 / JointState; chunks none,
lz4, zstd; with or without summary), align signals onto one uniform grid with gaps and
NaN runs reported, write the native format, inspect a log, import legacy CSV / MATLAB
data.  Imports nothing of ``antid``.
"""
from __future__ import annotations

from fieldlogs.lazy import lazy_exports

# public name -> module that defines it; loaded on first use (``import fieldlogs.errors``
# for an error class must not cost the MCAP, zstd and scipy.io imports of the readers)
_WHERE = {
    "DecodeLimits": "fieldlogs.reader",
    "Recording": "fieldlogs.align", "read_signals": "fieldlogs.align", "FieldLogError": "fieldlogs.errors",
    "LogInfo": "fieldlogs.inspect", "inspect_log": "fieldlogs.inspect", "check_log": "fieldlogs.inspect",
    "import_legacy": "fieldlogs.legacy",
    "load_table": "fieldlogs.legacy", "read_metadata": "fieldlogs.reader", "Selector": "fieldlogs.selectors",
    "parse_selector": "fieldlogs.selectors", "parse_selectors": "fieldlogs.selectors",
    "atomic_output": "fieldlogs.writer", "write_log": "fieldlogs.writer",
}

__all__ = sorted(_WHERE)


__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
