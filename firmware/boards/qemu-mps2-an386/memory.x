/* QEMU mps2-an386 (Cortex-M4F): 4 MiB of SSRAM at 0x0000_0000 holds the code
   (QEMU loads the ELF there with -kernel; the vector table is at 0), 4 MiB of
   SSRAM at 0x2000_0000 is data, bss and the stack (which cortex-m-rt puts at
   the top of RAM, growing down). See ARCHITECTURE.md at the repository root. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
