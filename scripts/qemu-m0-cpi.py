#!/usr/bin/env python3
"""Cycles per instruction of a Cortex-M0 binary's run in QEMU, by a static
timing model of the instructions it executed (QEMU counts instructions,
not cycles; the docs' "share of the micro:bit's core" is instructions
times this CPI). The micro:bit board's `bench-fixed` runs on
`mps2-an385` (a Cortex-M3 with the RAM the bench needs; the binary is
ARMv6-M code, so its instructions are the M0's).

    B=firmware/boards/qemu-microbit/target/thumbv6m-none-eabi/release
    qemu-system-arm -machine mps2-an385 -display none -monitor none \\
        -semihosting-config enable=on,target=native -icount shift=0 \\
        -serial null -d in_asm,exec,nochain -D /tmp/m0-trace.log \\
        -kernel $B/bench-fixed
    scripts/qemu-m0-cpi.py $B/bench-fixed /tmp/m0-trace.log list
    scripts/qemu-m0-cpi.py $B/bench-fixed /tmp/m0-trace.log SEGMENT

Segments are `scripts/qemu-profile.py`'s: SEGMENT k is what ran after the
k-th write to semihosting stdout (`HostStream::write_str`); `list` prints
every segment of more than 100 000 instructions with its CPI, so the
bench's cases show as its largest segments, in the order it runs them.

The model (ARMv6-M, zero wait states, the Cortex-M0's published timings):
ALU, compare and `muls` 1 cycle; a load or store 2; `push`/`pop`/`ldm`/
`stm` 1 + the registers moved (+3 for a `pop` of `pc`); `b` 3; a
conditional branch 3 taken, 1 not (taken: the next block run does not
start right after it); `bl` 4; `bx`/`blx` 3; a `mov` or `add` to `pc` 3.
It knows nothing of flash wait states (the nRF51's flash runs at the
core's 16 MHz) or bus contention: an estimate of the mean, not a bound.
"""
import collections
import re
import sys

import qemu_segments

COND = {"beq", "bne", "bcs", "bhs", "bcc", "blo", "bmi", "bpl", "bvs", "bvc",
        "bhi", "bls", "bge", "blt", "bgt", "ble"}
INSN = re.compile(r"^0x([0-9a-f]{8}):\s+([0-9a-f]{4})(?: ([0-9a-f]{4}))?\s+(\S+)\s*(.*)$")


def cost(mnemonic, ops):
    """(cycles, is a conditional branch) of one instruction; a conditional
    branch's cycles depend on where the run goes next."""
    m = mnemonic
    for suffix in (".w", ".n"):
        if m.endswith(suffix):
            m = m[: -len(suffix)]
    if m in ("push", "pop", "ldm", "stm", "ldmia", "stmia"):
        regs = ops.split("{", 1)[1] if "{" in ops else ""
        n = len(re.findall(r"\b(r\d+|lr|pc|sp)\b", regs)) if regs else 1
        return 1 + n + (3 if m == "pop" and "pc" in regs else 0), False
    if m in COND:
        return 0, True
    if m == "b":
        return 3, False
    if m == "bl":
        return 4, False
    if m in ("bx", "blx"):
        return 3, False
    if m.startswith("ldr") or m.startswith("str"):
        return 2, False
    if m in ("mov", "add") and "pc" in ops.split(",")[0]:
        return 3, False
    return 1, False


def main():
    elf, log, want = qemu_segments.args(__doc__)
    listing = want < 0
    mark = qemu_segments.write_str_mark(elf)
    # A translated block: its instructions as (pc, size, cycles, conditional).
    blocks, cur = {}, None
    insns, cycles = collections.Counter(), collections.Counter()
    seg, prev = 0, None

    def close(next_pc):
        # The previous block's last instruction, if a conditional branch:
        # taken when the run does not go on right after it.
        if prev is None:
            return
        pc, size, _, conditional = blocks[prev][-1]
        if conditional:
            cycles[seg] += 1 if next_pc == pc + size else 3

    with open(log, errors="replace") as f:
        for line in f:
            if line.startswith("Trace "):  # -d exec: one line per block run
                pc = int(re.search(r"\[[0-9a-f]+/([0-9a-f]+)/", line).group(1), 16)
                close(pc)
                seg += pc == mark
                if not listing and seg > want:
                    prev = None
                    break
                b = blocks.get(pc)
                prev = pc if b else None
                if b and (listing or seg == want):
                    insns[seg] += len(b)
                    cycles[seg] += sum(c for _, _, c, conditional in b if not conditional)
                elif not listing:
                    prev = None
            elif line.startswith("0x"):  # -d in_asm: one line per instruction
                m = INSN.match(line)
                if m is None:
                    continue
                if cur is None:
                    cur = []
                c, conditional = cost(m.group(4), m.group(5))
                cur.append((int(m.group(1), 16), 4 if m.group(3) else 2, c, conditional))
            else:  # "IN:" or the blank line ends a block
                if cur:
                    blocks[cur[0][0]] = cur
                cur = None
    if listing:
        for k in sorted(insns):
            if insns[k] > 100_000:
                print(f"segment {k:5d}: {insns[k]:12d} instructions, "
                      f"{cycles[k]:12d} cycles, CPI {cycles[k] / insns[k]:.3f}")
        return
    if insns[want] == 0:
        sys.exit(f"segment {want} is empty (the run printed {seg} pieces)")
    print(f"segment {want}: {insns[want]} instructions, {cycles[want]} cycles, "
          f"CPI {cycles[want] / insns[want]:.3f}")


if __name__ == "__main__":
    main()
