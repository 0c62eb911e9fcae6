"""The command line and the run's split into segments that
`qemu-profile.py` and `qemu-m0-cpi.py` share: `ELF LOG list|SEGMENT`,
SEGMENT k being what ran after the k-th entry to the board's
`HostStream::write_str` (each write to semihosting stdout)."""
import subprocess
import sys


def args(doc):
    """`(elf, log, want)` from the command line, `want` -1 for `list`;
    exits with `doc` as the usage otherwise."""
    if len(sys.argv) != 4:
        sys.exit(doc)
    elf, log, seg = sys.argv[1:]
    if seg == "list":
        return elf, log, -1
    try:
        return elf, log, int(seg)
    except ValueError:
        sys.exit(f"SEGMENT must be a number or `list`, not {seg!r}\n\n{doc}")


def write_str_mark(elf):
    """The address of `HostStream::write_str` in `elf` (by llvm-nm): the
    block whose run starts a new segment."""
    nm = subprocess.check_output(["llvm-nm", elf], text=True)
    marks = [l.split()[0] for l in nm.splitlines() if "HostStream" in l and "write_str" in l]
    if not marks:
        sys.exit(f"{elf}: no HostStream::write_str symbol to split the run at")
    return int(marks[0], 16)
