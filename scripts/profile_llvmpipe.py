#!/usr/bin/env python3
"""Where llvmpipe (lavapipe) spends a compute kernel's time, instruction by instruction.

`perf record` sees the kernels llvmpipe compiles as anonymous code ("[JIT]") without
symbols, and Mesa dumps the code it generates only in debug builds. This script:
1. runs the given command under `perf record`, with address randomisation off
   (`setarch -R`), so that the compiled kernels land at the same addresses;
2. while it runs, watches /proc/PID/maps for new anonymous executable mappings (each
   pipeline's code) and has gdb disassemble each one while the process still holds it;
3. counts the perf samples per instruction of those listings and prints, per mapping,
   the share of each function (llvmpipe compiles a kernel's main body and out-of-line
   helpers such as texel fetches; they end at `ret`) and the hottest blocks of
   instructions, with the samples of each instruction.

Needs perf (linux-perf) and gdb. Example (the GPU side of the traversal comparison):

    python3 scripts/profile_llvmpipe.py --blocks 4 -- \\
        target/release/ashray bench --compare-embree --runs 20 \\
        --scenes ../shared/assets/bench/bunny/bunny.glb

Loops over llvmpipe's 8 SIMD lanes (what a storage-buffer load or store becomes) show
as a bit test of the lane mask (`bt`), a scalar load or store and a bounds check, in a
loop of eight; a texel fetch is a helper of eight 16-byte loads and a transpose.
"""
import argparse
import collections
import os
import re
import subprocess
import sys
import tempfile
import time


def exec_mappings(pid):
    """Anonymous executable mappings of `pid` (start, end), under 16 MiB each."""
    out = []
    try:
        with open(f"/proc/{pid}/maps") as f:
            for line in f:
                fields = line.split()
                if "x" in fields[1] and len(fields) < 6:
                    lo, hi = (int(x, 16) for x in fields[0].split("-"))
                    if hi - lo < 1 << 24:
                        out.append((lo, hi))
    except OSError:
        pass
    return out


def disassemble(pid, lo, hi):
    """gdb's listing of [lo, hi) in the running process: [(address, text)]."""
    cmd = ["gdb", "-q", "-batch", "-p", str(pid), "-ex", f"x/{(hi - lo) // 3}i {lo:#x}"]
    text = subprocess.run(cmd, capture_output=True, text=True).stdout
    listing = []
    for line in text.splitlines():
        m = re.match(r"\s*(?:=>\s*)?(0x[0-9a-f]+)(?: <[^>]*>)?:\s*(.*)", line)
        if m:
            listing.append((int(m.group(1), 16), m.group(2)))
    return [(a, t) for a, t in listing if lo <= a < hi]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=3, help="hottest blocks to print per mapping")
    ap.add_argument("--block-size", type=int, default=40, help="instructions per block")
    ap.add_argument("command", nargs=argparse.REMAINDER, help="-- COMMAND ...")
    a = ap.parse_args()
    command = a.command[1:] if a.command[:1] == ["--"] else a.command
    if not command:
        ap.error("no command given")
    work = tempfile.mkdtemp(prefix="profile-llvmpipe-")
    data = os.path.join(work, "perf.data")
    perf = subprocess.Popen(
        ["perf", "record", "-q", "-o", data, "setarch", "-R", *command],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    # The traced process is perf's grandchild (perf → setarch, which execs the command).
    pid = None
    while pid is None and perf.poll() is None:
        time.sleep(0.2)
        try:
            kids = open(f"/proc/{perf.pid}/task/{perf.pid}/children").read().split()
        except OSError:
            kids = []
        pid = int(kids[0]) if kids else None
    listings = {}
    while perf.poll() is None:
        for lo, hi in exec_mappings(pid):
            if (lo, hi) not in listings:
                time.sleep(0.5)  # let the driver finish writing the code
                listings[(lo, hi)] = disassemble(pid, lo, hi)
                print(f"disassembled {lo:#x}-{hi:#x}", file=sys.stderr)
        time.sleep(0.1)
    if perf.returncode != 0:
        sys.exit(f"the command or perf failed (exit {perf.returncode}); perf data in {work}")
    script = subprocess.run(
        ["perf", "script", "-i", data, "-F", "ip,dso"], capture_output=True, text=True
    ).stdout
    ips = collections.Counter()
    for line in script.splitlines():
        fields = line.split()
        if len(fields) >= 2 and ("JIT" in fields[1] or "perf-" in fields[1]):
            ips[int(fields[0], 16)] += 1
    total = sum(ips.values())
    print(f"{total} samples in compiled kernels")
    # A later mapping can cover an earlier one's range (the driver reuses memory): each
    # sample goes to the last listing that holds its address.
    owner = {}
    for key, listing in listings.items():
        for addr, _ in listing:
            owner[addr] = key
    for (lo, hi), listing in listings.items():
        counts = [ips.get(addr, 0) if owner[addr] == (lo, hi) else 0 for addr, _ in listing]
        n = sum(counts)
        if n == 0:
            continue
        print(f"\n== mapping {lo:#x}-{hi:#x}: {n} samples ({100 * n / max(total, 1):.1f} %)")
        start = 0
        for k, (_, text) in enumerate(listing):
            if text.startswith("ret") or k == len(listing) - 1:
                s = sum(counts[start : k + 1])
                if s:
                    loops = sum(t.startswith("bt ") for _, t in listing[start : k + 1])
                    print(
                        f"  function at {listing[start][0]:#x}: {k + 1 - start} instructions, "
                        f"{100 * s / n:.1f} % of the mapping, {loops} lane-mask tests (bt)"
                    )
                start = k + 1
        size = a.block_size
        blocks = sorted(
            range(0, len(listing), size), key=lambda b: -sum(counts[b : b + size])
        )
        for b in blocks[: a.blocks]:
            s = sum(counts[b : b + size])
            print(f"  -- block at {listing[b][0]:#x}: {100 * s / n:.1f} % of the mapping")
            for (addr, text), c in zip(listing[b : b + size], counts[b : b + size]):
                print(f"  {c:6d}  {addr:#x}  {text[:80]}")


if __name__ == "__main__":
    main()
