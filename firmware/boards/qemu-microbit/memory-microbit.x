/* QEMU's `-machine microbit` (nRF51822, Cortex-M0): 256 KiB of flash at
   0x0000_0000 (the vector table is at 0) and RAM at 0x2000_0000, which holds
   data, bss and the stack (cortex-m-rt puts the stack at the top, growing
   down). 32 KiB: the nRF51822's QFAC option, which QEMU models with
   `-global nrf51-soc.sram-size=32768`; the micro:bit v1's 16 KiB (QFAA)
   cannot hold either node's 11.8 KB of stack beside a filter (README.md
   has the arithmetic). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 32K
}
