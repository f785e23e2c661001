# The Cortex-M targets of make firmware: the one source of their flags, boards and scalars.
# mk/firmware.mk includes this file; Python reads it (feasctrl_tools/targets.py), so it holds
# only plain assignments `FW_<TARGET>_<KEY> := value`, without make references or functions
# (the reader refuses anything else; tests/test_targets.py checks make sees the same values).
#
# FW_TARGETS: the targets in report order; each one builds in build/<robot>-<target, lower case>/.
#   _ARCH     compiler flags (also the multilib that newlib's libm is looked up for)
#   _FLOAT    1: the FLOAT=1 (single-precision) build of the library; 0: double
#   _CPU      the core, as the reports name it
#   _MACHINE  the QEMU board the replay runs on (-M)
FW_TARGETS := M7 M4F

# Cortex-M7, FPv5 double-precision FPU, double build (QEMU mps2-an500)
FW_M7_ARCH := -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb
FW_M7_FLOAT := 0
FW_M7_CPU := Cortex-M7
FW_M7_MACHINE := mps2-an500

# Cortex-M4F, FPv4 single-precision FPU, FLOAT=1 build (QEMU mps2-an386)
FW_M4F_ARCH := -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb
FW_M4F_FLOAT := 1
FW_M4F_CPU := Cortex-M4F
FW_M4F_MACHINE := mps2-an386
