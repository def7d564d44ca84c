"""Ingest benchmark: ``fieldlogs.read_signals`` against a bare mcap loop, speed and memory.

    .venv/bin/python bench/bench_ingest.py [--quick]

Two logs are generated in a temporary directory:

* block log: 4 channels at 1 kHz for 1 h (``--quick``: 5 min), 100-sample ``antid.SampleBlock``
  messages, zstd chunks (``fieldlogs.write_log``);
* ROS 2 log: ``sensor_msgs/msg/JointState`` at 1 kHz, one message per sample, 10 min
  (``--quick``: 1 min), written with mcap-ros2-support's writer.

For each, the bare loop is what a user would write with the mcap library alone:
``make_reader(f).iter_messages(topics)`` (or ``iter_decoded_messages`` with the ROS 2
decoder factory) and ``json.loads`` of every message, collecting the values.  Reported:
samples per CPU second of both (CPU time of this process: the machine may be shared),
their ratio, and the peak memory of ``read_signals`` in a fresh subprocess (tracemalloc
peak, and the growth of the peak RSS over the interpreter with everything imported)
against the size of the final arrays.

Targets: block logs >= 5 M samples/s on one core, within 1.5x of the bare
loop, peak memory <= 3x the final arrays (tracemalloc peak: every Python and numpy
allocation; the RSS growth, printed beside it, also holds glibc's heap slack).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from fieldlogs import read_signals, write_log
from fieldlogs.ros2 import JOINT_STATE

T0 = 1_700_000_000_000_000_000
TOPICS = ["/az/rate_cmd", "/az/encoder", "/az/tachometer", "/az/current"]
ROS_SELECTORS = ["/joint_states:velocity[azimuth]", "/joint_states:position[azimuth]"]


def make_block_log(path: str, seconds: int) -> int:
    n = seconds * 1000
    rng = np.random.default_rng(0)
    write_log(path, {t: (T0, 1_000_000, rng.standard_normal(n)) for t in TOPICS},
              {"sample_rate_hz": "1000", "input": TOPICS[0], "output": TOPICS[1]}, compression="zstd", block=100)
    return n * len(TOPICS)


def make_ros_log(path: str, seconds: int) -> int:
    n = seconds * 1000
    rng = np.random.default_rng(1)
    pos, vel = rng.standard_normal(n), rng.standard_normal(n)
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for k in range(n):
            t = T0 + k * 1_000_000
            w.write_message("/joint_states", schema, {
                "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""},
                "name": ["azimuth"], "position": [pos[k]], "velocity": [vel[k]], "effort": []}, log_time=t)
        w.finish()
    return n * len(ROS_SELECTORS)


def bare_blocks(path: str) -> int:
    # One array per message, one concatenate per topic: Python-float lists of a whole
    # hour would make this loop slow for reasons that have nothing to do with mcap.
    out = {t: [] for t in TOPICS}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=TOPICS):
            out[channel.topic].append(np.array(json.loads(message.data)["values"]))
    return sum(np.concatenate(v).size for v in out.values())


def bare_ros(path: str) -> int:
    pos, vel = [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for decoded in reader.iter_decoded_messages(topics=["/joint_states"]):
            i = decoded.decoded_message.name.index("azimuth")
            pos.append(decoded.decoded_message.position[i])
            vel.append(decoded.decoded_message.velocity[i])
    return len(np.array(pos)) + len(np.array(vel))


def timed(fn, *args) -> tuple[float, object]:
    """(CPU seconds of this process, result): on a shared machine CPU time, not wall time,
    says what one core does."""
    t = time.process_time()
    result = fn(*args)
    return time.process_time() - t, result


_MEMORY_CHILD = """
import json, sys, tracemalloc
from fieldlogs import read_signals

def hwm_kib():  # VmHWM, not ru_maxrss: that one keeps the parent's peak across fork + exec
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))

rss0 = hwm_kib()
if sys.argv[1] == "tracemalloc":
    tracemalloc.start()
rec = read_signals(sys.argv[2], sys.argv[3:])
peak = tracemalloc.get_traced_memory()[1] if tracemalloc.is_tracing() else 0
print(json.dumps({"traced": peak, "rss_kib": hwm_kib() - rss0, "arrays": sum(v.nbytes for v in rec.signals.values())}))
"""


def peak_memory(path: str, selectors: list[str]) -> tuple[float, float, float]:
    """(tracemalloc peak, ru_maxrss growth, final arrays) in MB, each run in a fresh interpreter.

    tracemalloc sees every Python and numpy allocation; the RSS growth (a run without
    tracemalloc) also counts allocator slack and file buffers.
    """
    def child(mode: str) -> dict:
        out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, mode, path, *selectors], check=True,
                             capture_output=True, text=True).stdout
        return json.loads(out)

    traced, plain = child("tracemalloc"), child("rss")
    return traced["traced"] / 2**20, plain["rss_kib"] / 1024, plain["arrays"] / 2**20


def report(name: str, path: str, n: int, bare, selectors: list[str], targets: bool) -> None:
    t_bare, n_bare = timed(bare, path)
    t_ours, rec = timed(read_signals, path, selectors)
    assert n_bare == n and sum(v.size for v in rec.signals.values()) == n
    peak, rss, arrays = peak_memory(path, selectors)
    print(f"{name}: {n:,} samples, file {os.path.getsize(path) / 2**20:.1f} MB")
    print(f"  bare mcap loop + decode : {t_bare:7.2f} CPU s  {n / t_bare / 1e6:6.2f} M samples/s")
    print(f"  fieldlogs.read_signals  : {t_ours:7.2f} CPU s  {n / t_ours / 1e6:6.2f} M samples/s"
          f"  ({t_ours / t_bare:.2f}x the bare loop's time)")
    print(f"  peak memory (tracemalloc): {peak:6.1f} MB for {arrays:.1f} MB of final arrays ({peak / arrays:.2f}x);"
          f" RSS growth {rss:.1f} MB ({rss / arrays:.2f}x)")
    if targets:
        ok = n / t_ours >= 5e6, t_ours <= 1.5 * t_bare, peak <= 3 * arrays
        print(f"  targets >=5M/s {'met' if ok[0] else 'MISSED'}, <=1.5x bare {'met' if ok[1] else 'MISSED'}, "
              f"<=3x memory {'met' if ok[2] else 'MISSED'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5-minute block log, 1-minute ROS 2 log")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        block, ros = os.path.join(tmp, "blocks.mcap"), os.path.join(tmp, "ros2.mcap")
        t, n = timed(make_block_log, block, 300 if args.quick else 3600)
        print(f"wrote block log in {t:.1f} CPU s (write_log: {n / t / 1e6:.2f} M samples/s)")
        report("block log, 4 x 1 kHz, 100-sample blocks, zstd", block, n, bare_blocks, TOPICS, True)
        t, n = timed(make_ros_log, ros, 60 if args.quick else 600)
        print(f"wrote ROS 2 log in {t:.1f} CPU s")
        report("ROS 2 JointState log, 1 kHz, one message per sample", ros, n, bare_ros, ROS_SELECTORS, False)


if __name__ == "__main__":
    main()
