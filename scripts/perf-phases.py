#!/usr/bin/env python3
"""Where the CPU lanes loop spends its time, by phase: the samples of a `perf record` of a
duffsweep binary built with line tables, each attributed to the innermost of the loop's phases
in its chain of inlined frames (quiet_block, fit_steps, cross_lanes, the scalar sample_clock,
run_group_as's general step, fit_push, ...), via llvm-symbolizer. docs/performance.md shows how
to build and record.

Usage: scripts/perf-phases.py PERF_DATA BINARY
"""
import collections
import json
import re
import subprocess
import sys

PHASES = [
    "fit_push", "cross_lanes", "sample_clock", "fit_steps", "quiet_block", "quiet_blocks_one",
    "quiet_steps", "quiet_sec_steps", "renorm_lanes", "run_group_as",
]


def short(name):
    """A frame's function name without its path, generics and symbol hash."""
    parts = name.split(" (")[0].split("<")[0].split("::")
    if len(parts) > 1 and re.fullmatch(r"h[0-9a-f]{16}", parts[-1]):
        parts = parts[:-1]
    return parts[-1]


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    data, binary = sys.argv[1], sys.argv[2]
    name = binary.rsplit("/", 1)[-1]
    # Where the binary's code was mapped, and its segments' file offsets and addresses.
    mmaps = subprocess.run(["perf", "script", "-i", data, "--show-mmap-events"],
                           capture_output=True, text=True).stdout
    start = pgoff = None
    for line in mmaps.splitlines():
        if "MMAP" in line and "r-xp" in line and line.rstrip().endswith("/" + name):
            inner = line.split("[", 1)[1].split("]", 1)[0]
            start = int(inner.split("(")[0], 16)
            pgoff = int(inner.split("@ ")[1].split()[0], 16)
            break
    if start is None:
        sys.exit(f"no executable mapping of {name} in {data}")
    shift = None
    for line in subprocess.run(["readelf", "-lW", binary], capture_output=True,
                               text=True).stdout.splitlines():
        f = line.split()
        if f and f[0] == "LOAD" and "E" in f[6:-1]:
            shift = int(f[2], 16) - int(f[1], 16)
    ips = collections.Counter(subprocess.run(["perf", "script", "-i", data, "-F", "ip"],
                                             capture_output=True, text=True).stdout.split())
    addrs = list(ips)
    query = "\n".join(hex(int(a, 16) - start + pgoff + shift) for a in addrs) + "\n"
    out = subprocess.run(["llvm-symbolizer", "--output-style=JSON", "-f", "-i", "-C",
                          "--obj=" + binary], input=query, capture_output=True, text=True).stdout
    recs = [json.loads(l) for l in out.splitlines() if l.strip()]
    by = collections.Counter()
    for a, r in zip(addrs, recs):
        frames = [short(s["FunctionName"]) for s in r["Symbol"]]
        key = "other: " + frames[-1][:50] if frames and frames[-1] else "outside the binary (kernel, libc)"
        for f in frames:
            if f in PHASES:
                key = f
                break
        by[key] += ips[a]
    total = sum(by.values())
    print(f"{total} samples")
    for k, v in by.most_common(16):
        print(f"{100 * v / total:6.2f} %  {k}")


if __name__ == "__main__":
    main()
