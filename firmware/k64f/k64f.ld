/* MK64FN1M0VLL12 (FRDM-K64F): 1 MB flash at 0, SRAM_L 64 KB at 0x1FFF0000, SRAM_U 192 KB at
   0x20000000. Vectors 0x000-0x3FF, Flash Configuration Field 0x400-0x40F, code from 0x410.
   .data/.bss live in SRAM_U; the main stack sits at the bottom of SRAM_L so that an overflow runs
   into unmapped memory below 0x1FFF0000 and faults instead of corrupting data. */
ENTRY(Reset_Handler)

MEMORY
{
  FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 1024K
  SRAM_L (rwx) : ORIGIN = 0x1FFF0000, LENGTH = 64K
  SRAM_U (rwx) : ORIGIN = 0x20000000, LENGTH = 192K
}

__stack_size = 16K;          /* main() and everything it calls (PSP) */
__handler_stack_size = 2K;   /* interrupts and fault handlers (MSP) */

SECTIONS
{
  .isr_vector 0x00000000 : { KEEP(*(.isr_vector)) } > FLASH
  ASSERT(SIZEOF(.isr_vector) <= 0x400, "vector table overlaps the Flash Configuration Field")

  .flash_config 0x00000400 : { KEEP(*(.flash_config)) } > FLASH
  ASSERT(SIZEOF(.flash_config) == 16, "Flash Configuration Field must be 16 bytes")

  .text 0x00000410 :
  {
    *(.text .text.*)
    *(.rodata .rodata.*)
    KEEP(*(.init)) KEEP(*(.fini))
    . = ALIGN(4);
  } > FLASH

  .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > FLASH

  .init_array : ALIGN(4)
  {
    __preinit_array_start = .; KEEP(*(.preinit_array)) __preinit_array_end = .;
    __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array)) __init_array_end = .;
  } > FLASH

  .data : ALIGN(4)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > SRAM_U AT > FLASH
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(4)
  {
    __bss_start = .;
    *(.bss .bss.*) *(COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > SRAM_U
  /* Kept by a reset, not cleared at start-up: the fault record (firmware/common/fault.hpp). */
  .noinit (NOLOAD) : ALIGN(4) { *(.noinit .noinit.*) } > SRAM_U

  /* No heap. `end` exists only so that a stray malloc still links and the image check
     (cmake/check_image.cmake: nm for malloc/free/_sbrk) can name it instead of a link error. */
  PROVIDE(end = __bss_end);

  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . += __stack_size;
    __stack_top = .;
  } > SRAM_L
  /* Above the main stack: an overflow of the main stack runs out of the RAM and faults while the
     handlers still have their own stack to run the fault path on. */
  .handler_stack (NOLOAD) : ALIGN(8)
  {
    __handler_stack_bottom = .;
    . += __handler_stack_size;
    __handler_stack_top = .;
  } > SRAM_L

  /DISCARD/ : { *(.ARM.attributes.discard) }
}
