/* QEMU's mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) have the same
   memory map (QEMU hw/arm/mps2.c; `info mtree` in QEMU 7.2 shows it):
   ZBT SSRAM1 at 0x0, 4 MiB, where the vector table and the image are
   loaded, and ZBT SSRAM 2&3 at 0x20000000, 4 MiB. Both are RAM under QEMU;
   the image is linked as if SSRAM1 were flash. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
