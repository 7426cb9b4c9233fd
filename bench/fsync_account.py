#!/usr/bin/env python3
"""Sums the time pointmark-server spends in fsync/fdatasync, by file kind.

  fsync_account.py STRACE_FILE FIRST_LINE CALLS

STRACE_FILE comes from `strace -f -T -e trace=openat,fsync,fdatasync -o FILE`
(lines "PID syscall(...) = RET <seconds>", split into "<unfinished ...>" and
"<... resumed>" halves when threads overlap). Only lines from FIRST_LINE (1 =
the start) on are counted; CALLS is the number of RPCs they cover, for the
per-call column. Prints a Markdown table. File descriptors are mapped to paths
through the openat calls (fds are shared by the process's threads).
"""
import os
import re
import sys

OPEN = re.compile(r'^(\d+)\s+openat\([^,]+, "([^"]+)".*= (\d+)')
SYNC = re.compile(r'^(\d+)\s+(fsync|fdatasync)\((\d+)')
RESUMED = re.compile(r'^(\d+)\s+<\.\.\. (fsync|fdatasync) resumed>.*<([0-9.]+)>\s*$')
OPEN_PART = re.compile(r'^(\d+)\s+openat\([^,]+, "([^"]+)".*<unfinished')
OPEN_RESUMED = re.compile(r'^(\d+)\s+<\.\.\. openat resumed>.*= (\d+)')
DONE = re.compile(r'<([0-9.]+)>\s*$')


def kind(path):
    if path.endswith("-wal"):
        return "SQLite WAL"
    if path.endswith("escrow.db"):
        return "SQLite database"
    if path.endswith(".tmp"):
        return "blob file (tmp, before rename)"
    if "/blobs" in path:
        return "blob directory (after mkdir / rename)"
    return "other: " + os.path.basename(path.rstrip("/"))


def main(argv):
    if len(argv) != 4:
        sys.exit(__doc__)
    first, calls = int(argv[2]), int(argv[3])
    fd_path = {}
    pending = {}  # pid -> kind of the fsync in flight
    opening = {}  # pid -> path of the openat in flight
    totals = {}   # kind -> [count, seconds]
    with open(argv[1]) as f:
        for number, line in enumerate(f, start=1):
            m = OPEN.match(line)
            if m:
                fd_path[m.group(3)] = m.group(2)
                continue
            m = OPEN_PART.match(line)
            if m:
                opening[m.group(1)] = m.group(2)
                continue
            m = OPEN_RESUMED.match(line)
            if m and m.group(1) in opening:
                fd_path[m.group(2)] = opening.pop(m.group(1))
                continue
            m = SYNC.match(line)
            if m:
                k = kind(fd_path.get(m.group(3), "fd " + m.group(3)))
                if "<unfinished" in line:
                    pending[m.group(1)] = k
                    continue
                d = DONE.search(line)
                if d and number >= first:
                    t = totals.setdefault(k, [0, 0.0])
                    t[0] += 1
                    t[1] += float(d.group(1))
                continue
            m = RESUMED.match(line)
            if m and m.group(1) in pending:
                k = pending.pop(m.group(1))
                if number >= first:
                    t = totals.setdefault(k, [0, 0.0])
                    t[0] += 1
                    t[1] += float(m.group(3))
    print(f"| fsync target | calls per RPC | ms per RPC (sum of {calls} RPCs / {calls}) |")
    print("|---|---|---|")
    all_n, all_s = 0, 0.0
    for k, (n, s) in sorted(totals.items(), key=lambda kv: -kv[1][1]):
        print(f"| {k} | {n / calls:.1f} | {1e3 * s / calls:.1f} |")
        all_n += n
        all_s += s
    print(f"| **all** | {all_n / calls:.1f} | {1e3 * all_s / calls:.1f} |")


if __name__ == "__main__":
    main(sys.argv)
