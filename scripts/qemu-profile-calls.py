#!/usr/bin/env python3
"""Where a QEMU run's instructions go, by function, with each library
routine (soft float, `__aeabi_lmul`, libm) charged to the firmware call
site that entered it: a shadow call stack over the trace (a block ending
in `bl`/`blx` pushes its return address, a block starting at a pushed
one pops to it), so the inclusive counts and the soft-float call sites
(llvm-symbolizer --inlining: the innermost three frames, and the
innermost firmware function) come out of one pass. For the Cortex-M0
bench (docs/BENCHMARKS.md, issue 14 phase 6):

    B=firmware/boards/qemu-microbit/target/thumbv6m-none-eabi/release
    qemu-system-arm -cpu cortex-m3 -machine mps2-an385 -display none \
        -monitor none -semihosting-config enable=on,target=native \
        -icount shift=0 -serial null -d in_asm,exec,nochain \
        -D /tmp/trace.log -kernel $B/bench-fixed
    W=$(llvm-nm $B/bench-fixed | grep 'HostStream.*write_str' | cut -c1-8)
    grep -n "/$W/" /tmp/trace.log | cut -d: -f1   # the writes' log lines
    scripts/qemu-profile-calls.py $B/bench-fixed /tmp/trace.log FIRST LAST

FIRST and LAST are log line numbers: the last write of the `measure:`
line before the case and the first of its `case:` line (the 400 x 10
case's are the 25th and 24th from the end of the list; the 112 x 10
case's, the bench's first, bracket the largest gap among the first 110).
The bench
enters `hstdout_fmt` only for `hprintln!`, which is why
`scripts/qemu-profile.py`'s split does not find its cases. The counts
include the bench's world simulation between the measured phases
(`bench_scenario::Circuit::advance`), which the bench's own numbers do
not. Needs llvm-nm and llvm-symbolizer.
"""
import sys, re, collections, subprocess, bisect
if len(sys.argv) != 5:
    sys.exit(__doc__)
elf, log, lo, hi = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
nm = subprocess.check_output(["llvm-nm", "-n", "--demangle", elf], text=True)
syms = []
for l in nm.splitlines():
    p = l.split(None, 2)
    if len(p) == 3 and p[1] in "tTwW":
        syms.append((int(p[0], 16) & ~1, re.sub(r"::h[0-9a-f]{16}$", "", p[2])))
syms.sort()
addrs = [a for a, _ in syms]
def fn(pc):
    i = bisect.bisect_right(addrs, pc) - 1
    return syms[i][1] if i >= 0 else "?"
blocks = {}
cur = None
excl = collections.Counter(); incl = collections.Counter(); ncalls = collections.Counter()
edge = collections.Counter()  # (caller, callee) -> inclusive instr
stack = []  # [retaddr, callee]
pending = False
lineno = 0
total = 0
softsite = collections.Counter()
softc = {}
def issoft(n):
    if n is None: return False
    r = softc.get(n)
    if r is None:
        r = softc[n] = n.startswith("compiler_builtins") or n.startswith("__") or n.startswith("libm")
    return r
rx = re.compile(r"\[[0-9a-f]+/([0-9a-f]+)/")
with open(log, errors="replace") as f:
    for line in f:
        lineno += 1
        c = line[0]
        if c == "T":
            cur = None
            if lineno < lo: continue
            if lineno > hi: break
            pc = int(rx.search(line).group(1), 16)
            for k in range(len(stack) - 1, max(-1, len(stack) - 25), -1):
                if stack[k][0] == pc:
                    del stack[k:]
                    break
            b = blocks.get(pc)
            if b is None: continue
            cnt, lastpc, lastop, f0 = b
            if pending:
                stack[-1][1] = f0; ncalls[f0] += 1; pending = False
            if issoft(f0):
                site = None
                for k in range(len(stack) - 1, -1, -1):
                    if issoft(stack[k][1]):
                        site = stack[k][2]
                    else:
                        break
                if site is not None:
                    softsite[site] += cnt
            total += cnt
            excl[f0] += cnt
            seen = {f0}; incl[f0] += cnt
            for fr in stack:
                g = fr[1]
                if g not in seen:
                    seen.add(g); incl[g] += cnt
            # attribute to top-level caller edges: immediate caller of each frame
            if stack:
                caller = stack[-2][1] if len(stack) >= 2 else "<root>"
                edge[(caller, stack[-1][1])] += cnt
            if lastop == "bl":
                stack.append([lastpc + 4, None, lastpc]); pending = True
            elif lastop == "blx":
                stack.append([lastpc + 2, None, lastpc]); pending = True
        elif c == "0":
            parts = line.split()
            pc = int(parts[0][:-1], 16)
            op = ""
            for t in parts[1:4]:
                if not (len(t) == 4 and all(ch in "0123456789abcdef" for ch in t)):
                    op = t; break
            if cur is None:
                cur = pc; blocks[cur] = [0, pc, op, fn(pc)]
            b = blocks[cur]; b[0] += 1; b[1] = pc; b[2] = op
        else:
            cur = None
print("total", total)
print("\nexclusive:")
for k, v in excl.most_common(45): print(f"{v:11d} {100*v/total:5.1f}% {k[:110]}")
print("\ninclusive:")
for k, v in incl.most_common(70): print(f"{v:11d} {100*v/total:5.1f}% calls={ncalls[k]:7d} {k[:110]}")
print("\nby caller -> callee (the callee frame on top):")
for (a, b2), v in edge.most_common(40): print(f"{v:11d} {100*v/total:5.1f}% {a[:60]} -> {b2[:60]}")

sites = sorted(softsite)
q = "\n".join(hex(p) for p in sites)
out = subprocess.run(["llvm-symbolizer", "--inlining=true", "--obj", elf], input=q, capture_output=True, text=True).stdout.strip().split("\n\n")
byloc = collections.Counter(); byfn = collections.Counter()
for pc, rec in zip(sites, out):
    L = rec.split("\n")
    fns = [L[i] for i in range(0, len(L), 2)]
    locs = [re.sub(r"^.*/(firmware|library)/", r"\1/", L[i]) for i in range(1, len(L), 2)]
    chain = " < ".join(f"{re.sub(r'^.*::', '', f)}@{l}" for f, l in zip(fns[:3], locs[:3]))
    byloc[chain] += softsite[pc]
    # attribute to innermost non-core function
    k = next((i for i, f in enumerate(fns) if "firmware" in f and "arith::Arith" not in f), 0)
    byfn[re.sub(r"::h[0-9a-f]+$","",fns[k])[-90:]] += softsite[pc]
print("\nsoft-float by call site (innermost 3 frames):")
for k, v in byloc.most_common(60): print(f"{v:11d} {100*v/total:5.1f}% {k[:240]}")
print("\nsoft-float by firmware function (inlined):")
for k, v in byfn.most_common(30): print(f"{v:11d} {100*v/total:5.1f}% {k}")
