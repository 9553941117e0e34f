/* qemu-system-arm -machine mps2-an386 (Cortex-M4F, ARM AN386 FPGA image):
   SSRAM1, 4 MiB at 0x0000_0000 (holds the code, "flash" here);
   SSRAM2/3, 4 MiB at 0x2000_0000 (data). A 256 KiB part is checked by the
   footprint report, not by this link. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
