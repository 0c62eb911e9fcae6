/* BBC micro:bit v1 as QEMU's `-machine microbit` models it: an nRF51822 with
   256 KiB of flash at 0x0000_0000 (the vector table is at 0) and 16 KiB of
   RAM at 0x2000_0000, which holds data, bss and the stack (cortex-m-rt puts
   the stack at the top, growing down). README.md has the RAM arithmetic. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
