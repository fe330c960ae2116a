/* mps2-an386: code in ZBT SSRAM1 at 0, data in SSRAM2 at 0x20000000. */
MEMORY
{
  FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 256K
}

ENTRY(reset)

SECTIONS
{
  .vector_table ORIGIN(FLASH) : { KEEP(*(.vector_table)) } > FLASH
  .text : { *(.text .text.*) } > FLASH
  .rodata : { *(.rodata .rodata.*) } > FLASH
  .data : AT(ADDR(.rodata) + SIZEOF(.rodata)) {
    _sdata = .; *(.data .data.*); . = ALIGN(4); _edata = .;
  } > RAM
  _sidata = LOADADDR(.data);
  .bss (NOLOAD) : { _sbss = .; *(.bss .bss.*); . = ALIGN(4); _ebss = .; } > RAM
  _stack_limit = ALIGN(_ebss, 8);
  _stack_top = ORIGIN(RAM) + LENGTH(RAM);
  /DISCARD/ : { *(.ARM.exidx .ARM.exidx.* .ARM.extab.*) }
}
