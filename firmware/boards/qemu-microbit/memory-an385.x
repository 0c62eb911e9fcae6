/* QEMU mps2-an385 (Cortex-M3): 4 MiB of SSRAM at 0x0000_0000 for the code,
   4 MiB at 0x2000_0000 for data, bss and the stack. The bench binary runs
   here: thumbv6m code, with room for cases that do not fit in 16 KiB. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
