/* STM32F401RE (NUCLEO-F401RE): 512 KiB of flash at 0x0800_0000 (the vector
   table is at its start; the boot pins map it to 0 at reset), 96 KiB of SRAM
   at 0x2000_0000 holding .data, .bss and the stack (which cortex-m-rt puts at
   the top of RAM, growing down). RM0368 section 2.3, DS10086 table 10. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 512K
  RAM   : ORIGIN = 0x20000000, LENGTH = 96K
}
