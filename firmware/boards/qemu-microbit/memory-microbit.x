/* QEMU's `-machine microbit` (nRF51822, Cortex-M0): 256 KiB of flash at
   0x0000_0000 (the vector table is at 0) and RAM at 0x2000_0000, which holds
   data, bss and the stack (cortex-m-rt puts the stack at the top, growing
   down). 16 KiB: the micro:bit v1's nRF51822 (QFAA), QEMU's default;
   the nodes fit it with 16 detections a step (`max-detections-16`) and
   the particle capacities README.md works out. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
