# firmware_c/Makefile — the one build entry for the HIL firmware.
#
#   make -C firmware_c host GEN_DIR=/abs/path/to/controller  -> $(BUILD_DIR)/host/tiltfw-host
#   make -C firmware_c <board> GEN_DIR=...                   -> $(BUILD_DIR)/<board>/tiltfw.elf
#                                                              (f405, the flashed board: also .bin, .hex)
#
# Bare-metal boards (BOARDS below; each also writes tiltfw.map and link.log):
#   m4f        Cortex-M4F on QEMU mps2-an386 (the lockstep HIL build: the board clock stands still
#              while the core waits; boards/mps2-an386/board_mps2.c)
#   m4f-rt     the same with the wall-clock board clock (for -icount sleep=on: failsafe tests, the
#              real-time HIL mode)
#   m4f-semihost  the m4f build with the emulator-only link (TILT_LINK_SEMIHOST=1,
#              boards/semihost_link.c): two host FIFOs through semihosting SYS_READ/SYS_WRITE, a
#              frame per trap instead of QEMU's UART model's byte per main-loop pass (the lockstep
#              speed; hil/transports.py QemuSemihostTransport). Same step code.
#   m7         Cortex-M7 (FPv5, -mfpu=fpv5-d16) on QEMU mps2-an500: the an386's memory map and UARTs
#              (QEMU hw/arm/mps2.c), so the same board code, built for the M7
#   m7-semihost   the m7 build with the emulator-only link (as m4f-semihost)
#   f405       STM32F405 (boards/stm32f405/): the image a user flashes (CCM at 0x10000000)
#   f405-qemu  the same sources linked for QEMU's netduinoplus2 (no CCM there: the CCM region at
#              0x20020000, inside the 192 KiB QEMU maps; stm32f405_qemu.ld)
#   f405-semihost the f405-qemu build with the emulator-only link (as m4f-semihost; never flashed:
#              a semihosting call without a debugger faults on silicon)
#
# GEN_DIR   folder with the exported controller (tilt_ctl_model.h and the .c files to compile)
# BUILD_DIR output folder (default ../build/fw); the MAVLink C headers are generated into
#           $(MAVDIR) at build time, never committed
# MAVDIR    folder of the generated MAVLink C headers (default $(BUILD_DIR)/mavlink; hil/build.py
#           passes one folder per dialect and pymavlink, shared by every build tree: mavlink_dir())
# MAVGEN    the Python that runs pymavlink's mavgen (default ../.venv/bin/python)
# M4F_EXTRA extra compiler flags for every bare-metal board's objects (tests use -DTILT_MPS2_FAULT_TEST)
# HOST_EXTRA extra compiler flags for the host build (hil/build.py passes -mfma when the CPU has FMA)
#
# mavgen resolves <include> relative to the dialect's folder, so the rule copies tiltctl.xml next to
# copies of pymavlink's common.xml, standard.xml and minimal.xml in $(MAVDIR)/xml.

HERE      := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
BUILD_DIR ?= $(HERE)/../build/fw
MAVGEN    ?= $(HERE)/../.venv/bin/python
GEN_DIR   ?=

override BUILD_DIR := $(abspath $(BUILD_DIR))
ifneq ($(GEN_DIR),)
override GEN_DIR := $(abspath $(GEN_DIR))
endif

MAVDIR    ?= $(BUILD_DIR)/mavlink
override MAVDIR := $(abspath $(MAVDIR))
MAVHDR    := $(MAVDIR)/tiltctl/mavlink.h
XML       := $(HERE)/proto/tiltctl.xml

# The controller: every .c of GEN_DIR, and the runtime's C (tiltctl.common.paths.RUNTIME_SOURCES)
# that GEN_DIR does not provide itself (the HIL tests' fake controller has its own tilt_ctl.c/.h);
# GEN_DIR comes first in the include and source search paths for the same reason.
RUNTIME   := tilt_ctl.c tilt_traj.c tilt_math.c
GEN_SRCS  := $(wildcard $(GEN_DIR)/*.c)
RT_SRCS   := $(addprefix $(HERE)/,$(filter-out $(notdir $(GEN_SRCS)),$(RUNTIME)))
FW_SRCS   := $(HERE)/tilt_fw.c $(RT_SRCS) $(GEN_SRCS)
# MAVLink's generated headers are third-party code: -isystem keeps their warnings out of -Werror.
INCLUDES  := -I$(GEN_DIR) -I$(HERE) -isystem $(MAVDIR)

# The strict set every generated file is also built with (tiltctl.common.toolchain.STRICT_WARNINGS).
WARN      := -std=c99 -Wall -Wextra -Werror -pedantic -Wconversion -Wdouble-promotion -Wfloat-equal -Wswitch-enum
# -fno-math-errno must come after any -fno-fast-math (which turns math-errno back on)
DETERMIN  := -ffp-contract=off -fno-math-errno

# ---- host ------------------------------------------------------------------------------------
# clang, where SIL is built by gcc (tiltctl.common.toolchain.HOST_FIRMWARE_CC): host verdicts cross compilers
HOST_CC     ?= clang
HOST_DIR    := $(BUILD_DIR)/host
HOST_CFLAGS := -O2 $(HOST_EXTRA) $(WARN) -fno-fast-math $(DETERMIN) $(INCLUDES) -MMD -MP
HOST_SRCS   := $(FW_SRCS) $(HERE)/boards/host/board_host.c
HOST_OBJS   := $(patsubst %.c,$(HOST_DIR)/obj/%.o,$(notdir $(HOST_SRCS)))
HOST_BIN    := $(HOST_DIR)/tiltfw-host

# ---- bare-metal boards ---------------------------------------------------------------------------
ARM_CC     ?= arm-none-eabi-gcc
OBJCOPY    ?= arm-none-eabi-objcopy
CPU_M4F    := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
# The M7's FPv5 has double-precision hardware: the control path is float32 and must not use it
# (tests/hil/test_boards.py checks the disassembly for .f64).
CPU_M7     := -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16
MPS2_DIR   := $(HERE)/boards/mps2-an386
F405_DIR   := $(HERE)/boards/stm32f405
ARM_COMMON := -O2 $(M4F_EXTRA) -ffunction-sections -fdata-sections $(DETERMIN) $(WARN) -fstack-usage \
              -fcallgraph-info=su -I$(HERE)/boards -MMD -MP

BOARDS := m4f m4f-rt m4f-semihost m7 m7-semihost f405 f405-qemu f405-semihost
# Per board: CPU flags, board folder, linker script, start-up sources (the firmware's and every
# bare-metal program's), the board's hooks file(s), extra flags. A *-semihost build is its board's
# lockstep build with the emulator-only byte hooks (SEMIHOST_LINK) in place of the UART's.
SEMIHOST_LINK := $(HERE)/boards/semihost_link.c
SEMIHOST_DEFS := -DTILT_LINK_SEMIHOST=1
m4f_CPU   := $(CPU_M4F)
m4f_DIR   := $(MPS2_DIR)
m4f_LD    := $(MPS2_DIR)/mps2_an386.ld
m4f_BASE  := $(MPS2_DIR)/startup.c $(MPS2_DIR)/uart_mps2.c $(HERE)/boards/cortex_m.c $(HERE)/boards/semihost.c
m4f_HOOKS := $(MPS2_DIR)/board_mps2.c
m4f_DEFS  :=
m4f-rt_CPU   := $(CPU_M4F)
m4f-rt_DIR   := $(MPS2_DIR)
m4f-rt_LD    := $(m4f_LD)
m4f-rt_BASE  := $(m4f_BASE)
m4f-rt_HOOKS := $(m4f_HOOKS)
m4f-rt_DEFS  := -DTILT_MPS2_REALTIME=1
m4f-semihost_CPU   := $(CPU_M4F)
m4f-semihost_DIR   := $(MPS2_DIR)
m4f-semihost_LD    := $(m4f_LD)
m4f-semihost_BASE  := $(m4f_BASE)
m4f-semihost_HOOKS := $(m4f_HOOKS) $(SEMIHOST_LINK)
m4f-semihost_DEFS  := $(SEMIHOST_DEFS)
m7_CPU   := $(CPU_M7)
m7_DIR   := $(MPS2_DIR)
m7_LD    := $(m4f_LD)
m7_BASE  := $(m4f_BASE)
m7_HOOKS := $(m4f_HOOKS)
m7_DEFS  :=
m7-semihost_CPU   := $(CPU_M7)
m7-semihost_DIR   := $(MPS2_DIR)
m7-semihost_LD    := $(m4f_LD)
m7-semihost_BASE  := $(m4f_BASE)
m7-semihost_HOOKS := $(m4f_HOOKS) $(SEMIHOST_LINK)
m7-semihost_DEFS  := $(SEMIHOST_DEFS)
f405_CPU   := $(CPU_M4F)
f405_DIR   := $(F405_DIR)
f405_LD    := $(F405_DIR)/stm32f405.ld
f405_BASE  := $(F405_DIR)/startup_stm32f405.c $(F405_DIR)/clock_stm32f405.c $(F405_DIR)/usart_stm32f405.c \
              $(HERE)/boards/cortex_m.c $(HERE)/boards/semihost.c
f405_HOOKS := $(F405_DIR)/board_stm32f405.c
f405_DEFS  :=
f405-qemu_CPU   := $(CPU_M4F)
f405-qemu_DIR   := $(F405_DIR)
f405-qemu_LD    := $(F405_DIR)/stm32f405_qemu.ld
f405-qemu_BASE  := $(f405_BASE)
f405-qemu_HOOKS := $(f405_HOOKS)
f405-qemu_DEFS  :=
f405-semihost_CPU   := $(CPU_M4F)
f405-semihost_DIR   := $(F405_DIR)
f405-semihost_LD    := $(f405-qemu_LD)
f405-semihost_BASE  := $(f405_BASE)
f405-semihost_HOOKS := $(f405_HOOKS) $(SEMIHOST_LINK)
f405-semihost_DEFS  := $(SEMIHOST_DEFS)

board_cflags  = $($(1)_CPU) $(ARM_COMMON) $($(1)_DEFS) $(INCLUDES) -I$($(1)_DIR)
board_ldflags = $($(1)_CPU) -nostartfiles -specs=nano.specs -specs=nosys.specs -Wl,--gc-sections \
                -L$($(1)_DIR) -T$($(1)_LD)

# Rebuild the objects when the flags (e.g. M4F_EXTRA) or the controller folder change: each build
# tree keeps a stamp of its flags, rewritten only when they differ.
define flags_stamp
$(shell mkdir -p $(1) && { echo '$(2)' | cmp -s - $(1)/.flags || echo '$(2)' > $(1)/.flags; })
endef
$(call flags_stamp,$(HOST_DIR),$(HOST_CFLAGS) $(GEN_SRCS))

# One compile rule per source file, by its full path: a controller folder's file of the same name as
# a runtime file is taken instead of it (make's own search would find firmware_c/'s first).
# $(1) build tree, $(2) source, $(3) compiler and flags, $(4) extra prerequisites
define compile_rule
$(1)/obj/$(basename $(notdir $(2))).o: $(2) $(1)/.flags $(4)
	@mkdir -p $$(dir $$@)
	$(3) -c $$< -o $$@
endef

# The firmware of one board: $(BUILD_DIR)/<board>/tiltfw.elf, and for a board a user flashes
# (FLASHED_BOARDS) .bin (raw, from the flash origin) and .hex (Intel HEX, with addresses) for the
# flashing tools. The emulator-only builds get no flashable image: a semihosting build would fault
# on silicon, and the QEMU link of the F405 has no CCM.
FLASHED_BOARDS := f405
flashed      = $(filter $(1),$(FLASHED_BOARDS))
board_images = $($(1)_OUT)/tiltfw.elf $(if $(call flashed,$(1)),$($(1)_OUT)/tiltfw.bin $($(1)_OUT)/tiltfw.hex)
define board_firmware
$(1)_SRCS := $$(FW_SRCS) $$($(1)_BASE) $$($(1)_HOOKS)
$(1)_OUT  := $$(BUILD_DIR)/$(1)
$(1)_OBJS := $$(patsubst %.c,$$($(1)_OUT)/obj/%.o,$$(notdir $$($(1)_SRCS)))
$$(call flags_stamp,$$($(1)_OUT),$$(call board_cflags,$(1)) $$(GEN_SRCS))
$$(foreach s,$$($(1)_SRCS),$$(eval $$(call compile_rule,$$($(1)_OUT),$$(s),$$(ARM_CC) $$(call board_cflags,$(1)),$$(MAVHDR) | check-gen)))
$$($(1)_OUT)/tiltfw.elf: $$($(1)_OBJS) $$($(1)_LD) $$(wildcard $$($(1)_DIR)/*.ld)
	$$(ARM_CC) $$($(1)_OBJS) $$(call board_ldflags,$(1)) -Wl,-Map=$$($(1)_OUT)/tiltfw.map \
	  -Wl,--print-memory-usage -o $$@ -lm > $$($(1)_OUT)/link.log || { cat $$($(1)_OUT)/link.log; exit 1; }
$$($(1)_OUT)/tiltfw.bin: $$($(1)_OUT)/tiltfw.elf
	$$(OBJCOPY) -O binary $$< $$@
$$($(1)_OUT)/tiltfw.hex: $$($(1)_OUT)/tiltfw.elf
	$$(OBJCOPY) -O ihex $$< $$@
.PHONY: $(1)
$(1): $$(call board_images,$(1))
	@$$(if $$(call flashed,$(1)),:,rm -f $$($(1)_OUT)/tiltfw.bin $$($(1)_OUT)/tiltfw.hex)
-include $$($(1)_OBJS:.o=.d)
endef
$(foreach b,$(BOARDS),$(eval $(call board_firmware,$(b))))

# ---- a bare-metal program on a board (benchmarks, tests) ------------------------------------------
# make -C firmware_c program PROGRAM_NAME=x PROGRAM_SRCS="/abs/a.c ..." [PROGRAM_BOARD=m4f|m7|f405-qemu]
#      [PROGRAM_EXTRA=...] [PROGRAM_OPT=-O2]
#   -> $(BUILD_DIR)/program/<board>/x/x.elf: the board's start-up (FPU on, .data/.bss, main's status
#   out through semihosting), its UART, semihost.c (tilt_semihost_write0/put_hex/exit), tilt_math.c
#   and PROGRAM_SRCS, which define main; the firmware's flags and link. Run it with hil.baremetal.
PROGRAM_NAME  ?= program
PROGRAM_SRCS  ?=
PROGRAM_EXTRA ?=
PROGRAM_OPT   ?= -O2
PROGRAM_BOARD ?= m4f
ifeq ($(filter $(PROGRAM_BOARD),$(BOARDS)),)
$(error PROGRAM_BOARD=$(PROGRAM_BOARD): expected one of $(BOARDS))
endif
PROG_DIR    := $(BUILD_DIR)/program/$(PROGRAM_BOARD)/$(PROGRAM_NAME)
PROG_SRCS   := $($(PROGRAM_BOARD)_BASE) $(HERE)/tilt_math.c $(PROGRAM_SRCS)
PROG_OBJS   := $(patsubst %.c,$(PROG_DIR)/obj/%.o,$(notdir $(PROG_SRCS)))
PROG_CFLAGS := $($(PROGRAM_BOARD)_CPU) $(PROGRAM_OPT) -ffunction-sections -fdata-sections $(DETERMIN) $(WARN) \
               $(PROGRAM_EXTRA) -I$(HERE) -I$($(PROGRAM_BOARD)_DIR) -I$(HERE)/boards -MMD -MP
PROG_ELF    := $(PROG_DIR)/$(PROGRAM_NAME).elf
ifneq ($(PROGRAM_SRCS),)
$(call flags_stamp,$(PROG_DIR),$(PROG_CFLAGS) $(PROG_SRCS))
endif

.PHONY: all host program mavlink clean check-gen
all: host $(BOARDS)
host: $(HOST_BIN)
program: $(PROG_ELF)
mavlink: $(MAVHDR)

check-gen:
	@test -n "$(GEN_DIR)" || { echo "error: set GEN_DIR to the controller folder (tilt_ctl.h + .c)"; exit 1; }
	@test -f "$(GEN_DIR)/tilt_ctl_model.h" -o -f "$(GEN_DIR)/tilt_ctl.h" || { echo "error: $(GEN_DIR) holds no exported controller (tilt_ctl_model.h); run tiltctl export"; exit 1; }

$(MAVHDR): $(XML)
	@mkdir -p $(MAVDIR)/xml
	@defs=$$($(MAVGEN) -c 'import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), "dialects", "v20"))') && \
	  cp $$defs/common.xml $$defs/standard.xml $$defs/minimal.xml $(MAVDIR)/xml/
	cp $(XML) $(MAVDIR)/xml/tiltctl.xml
	$(MAVGEN) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 --output=$(MAVDIR) $(MAVDIR)/xml/tiltctl.xml > $(MAVDIR)/mavgen.log 2>&1 || { cat $(MAVDIR)/mavgen.log; exit 1; }
	@! grep -q ERROR $(MAVDIR)/mavgen.log || { cat $(MAVDIR)/mavgen.log; exit 1; }
	@touch $@

$(foreach s,$(HOST_SRCS),$(eval $(call compile_rule,$(HOST_DIR),$(s),$(HOST_CC) $(HOST_CFLAGS),$(MAVHDR) | check-gen)))
$(foreach s,$(PROG_SRCS),$(eval $(call compile_rule,$(PROG_DIR),$(s),$(ARM_CC) $(PROG_CFLAGS),)))

$(HOST_BIN): $(HOST_OBJS)
	$(HOST_CC) $(HOST_OBJS) -o $@ -lm

$(PROG_ELF): $(PROG_OBJS) $($(PROGRAM_BOARD)_LD)
	$(ARM_CC) $(PROG_OBJS) $(call board_ldflags,$(PROGRAM_BOARD)) -o $@ -lm > $(PROG_DIR)/link.log || { cat $(PROG_DIR)/link.log; exit 1; }

clean:
	rm -rf $(HOST_DIR) $(addprefix $(BUILD_DIR)/,$(BOARDS)) $(MAVDIR)

-include $(HOST_OBJS:.o=.d) $(PROG_OBJS:.o=.d)
