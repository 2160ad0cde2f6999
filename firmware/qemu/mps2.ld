/* QEMU mps2-an386: 4 MB code memory at 0 (loaded by -kernel), 4 MB data memory at 0x20000000.
   The main stack is at the start of RAM (an overflow leaves the RAM and faults), the handlers'
   stack above it. */
ENTRY(Reset_Handler)

MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

__stack_size = 16K;          /* main() and everything it calls (PSP) */
__handler_stack_size = 2K;   /* interrupts and fault handlers (MSP) */

SECTIONS
{
  .isr_vector 0x00000000 : { KEEP(*(.isr_vector)) } > CODE
  .text :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    KEEP(*(.init)) KEEP(*(.fini))
    . = ALIGN(4);
  } > CODE
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE
  .init_array : ALIGN(4)
  {
    __preinit_array_start = .; KEEP(*(.preinit_array)) __preinit_array_end = .;
    __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array)) __init_array_end = .;
  } > CODE
  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . += __stack_size;
    __stack_top = .;
  } > RAM
  /* Above the main stack: an overflow of the main stack runs out of the RAM and faults while the
     handlers still have their own stack to run the fault path on. */
  .handler_stack (NOLOAD) : ALIGN(8)
  {
    __handler_stack_bottom = .;
    . += __handler_stack_size;
    __handler_stack_top = .;
  } > RAM
  .data : ALIGN(4)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM AT > CODE
  __data_load = LOADADDR(.data);
  .bss (NOLOAD) : ALIGN(4)
  {
    __bss_start = .;
    *(.bss .bss.*) *(COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > RAM
  /* Kept by a reset, not cleared at start-up: the fault record (firmware/common/fault.hpp). */
  .noinit (NOLOAD) : ALIGN(4) { *(.noinit .noinit.*) } > RAM

  /* No heap. `end` exists only so that a stray malloc still links and the image check
     (cmake/check_image.cmake: nm for malloc/free/_sbrk) can name it instead of a link error. */
  PROVIDE(end = __bss_end);
}
