#!/usr/bin/env python3
"""Where the Cortex-M4F's instructions go: a per-source-line profile of a
board binary run in QEMU (deterministic: it counts executed instructions).

    ELF=firmware/boards/qemu-mps2-an386/target/thumbv7em-none-eabihf/release/bench
    qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -display none \\
        -monitor none -semihosting-config enable=on,target=native \\
        -icount shift=0 -serial null -d in_asm,exec,nochain \\
        -D /tmp/qemu-trace.log -kernel "$ELF"
    scripts/qemu-profile.py "$ELF" /tmp/qemu-trace.log list   # the segments
    scripts/qemu-profile.py "$ELF" /tmp/qemu-trace.log 130

The log of the `bench` binary's whole run is about 6 GB. SEGMENT k is what
ran after the k-th write to semihosting stdout (each piece a `write!`
formats enters `HostStream::write_str` once; a line is several), so the
numbers move when the printing does: `list` prints every segment of more
than 100 000 instructions. For `bench` (seven cases, rustc 1.95.0), 130 is
the measured steps of 1000 particles x 1 detection (15.6 M instructions,
after its warm-up, 125) and 154 those of 1000 x 40. Prints the
instructions by function and by source line; a line inlined into
`firmware/src/filter/` is charged to the innermost filter line it was
inlined into, so a kernel's cost shows at its call site. Needs llvm-nm and
llvm-symbolizer (Debian: llvm).
"""
import collections
import re
import subprocess
import sys

import qemu_segments


def main():
    elf, log, want = qemu_segments.args(__doc__)
    listing = want < 0
    mark = qemu_segments.write_str_mark(elf)
    blocks, runs, seg, cur = {}, collections.Counter(), 0, None
    sizes = collections.Counter()
    with open(log, errors="replace") as f:
        for line in f:
            if line.startswith("Trace "):  # -d exec: one line per block run
                pc = int(re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line).group(1), 16)
                seg += pc == mark
                if listing:
                    sizes[seg] += len(blocks.get(pc, ()))
                elif seg == want:
                    runs[pc] += 1
                elif seg > want:
                    break
            elif line.startswith("0x"):  # -d in_asm: one line per instruction
                pc = int(line.split(":")[0], 16)
                if cur is None:
                    cur = pc
                    blocks[cur] = []
                blocks[cur].append(pc)
            else:  # "IN:" or the blank line ends a block
                cur = None
    if listing:
        for k in sorted(sizes):
            if sizes[k] > 100_000:
                print(f"segment {k:5d}: {sizes[k]:12d} instructions")
        return
    per_pc = collections.Counter()
    for start, n in runs.items():
        for pc in blocks.get(start, []):
            per_pc[pc] += n
    total = sum(per_pc.values())
    if total == 0:
        sys.exit(f"segment {want} is empty (the run printed {seg} lines)")
    pcs = sorted(per_pc)
    query = "\n".join(hex(p) for p in pcs)

    def symbolize(inlining):
        out = subprocess.run(
            ["llvm-symbolizer", f"--inlining={'true' if inlining else 'false'}", "--obj", elf],
            input=query, capture_output=True, text=True, check=True).stdout
        return out.strip().split("\n\n")

    by_fn, by_line = collections.Counter(), collections.Counter()
    for pc, rec in zip(pcs, symbolize(False)):
        by_fn[rec.split("\n")[0][:90]] += per_pc[pc]
    for pc, rec in zip(pcs, symbolize(True)):
        lines = rec.split("\n")
        locs = [lines[i] for i in range(1, len(lines), 2)]
        pick = [l for l in locs if "src/filter/" in l] or locs or ["?"]
        loc = re.sub(r":\d+$", "", re.sub(r"^.*/(firmware|library)/", r"\1/", pick[0]))
        by_line[loc] += per_pc[pc]
    print(f"segment {want}: {total} instructions")
    print("\nby function:")
    for name, n in by_fn.most_common(15):
        print(f"{n:12d} {100 * n / total:5.1f}%  {name}")
    print("\nby source line:")
    for loc, n in by_line.most_common(40):
        print(f"{n:12d} {100 * n / total:5.1f}%  {loc}")


if __name__ == "__main__":
    try:
        main()
    except BrokenPipeError:  # `| head`
        sys.exit(0)
