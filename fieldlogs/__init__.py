"""fieldlogs: the MCAP field-log format of antenna servo tests (shared/fieldlogs-format.md).

Read any variant (JSON SampleBlock / Sample, ROS 2 Float64 / JointState; chunks none,
lz4, zstd; with or without summary), align signals onto one uniform grid with gaps and
NaN runs reported, write the native format, inspect a log, import legacy CSV / MATLAB
data.  Imports nothing of ``antid``.
"""
from fieldlogs.align import Recording, read_signals
from fieldlogs.errors import FieldLogError
from fieldlogs.inspect import LogInfo, inspect_log
from fieldlogs.legacy import import_legacy, load_table
from fieldlogs.reader import read_metadata
from fieldlogs.selectors import Selector, parse_selector
from fieldlogs.writer import atomic_output, write_log

__all__ = ["FieldLogError", "LogInfo", "Recording", "Selector", "atomic_output", "import_legacy", "inspect_log",
           "load_table", "parse_selector", "read_metadata", "read_signals", "write_log"]
