# mk/cross.mk — ARCH=aarch64 | armv7: cross builds with Debian's toolchains, run under qemu-user.
#
#   make ARCH=aarch64 [STATIC=1]   aarch64-linux-gnu-g++ (g++-aarch64-linux-gnu) into build-aarch64/
#   make ARCH=armv7 [STATIC=1]     arm-linux-gnueabihf-g++ (g++-arm-linux-gnueabihf), ARMv7-A with
#                                  NEON and hard float, into build-armv7/
#   make test ARCH=aarch64         the ARM test subset under qemu-aarch64-static (docs/arm.md):
#                                  every test that runs in-process, then a 10-frame capture whose
#                                  joints are compared with the x86 build's (tools/arm_capture_check.sh)
#   make cross-deps                the toolchains and qemu-user-static (tools/deps.sh cross)
#
# Read by the top-level Makefile before any rule (it needs CXX, BUILD and the source filters
# early); the wildcard include of mk/*.mk reads it a second time, which the guard skips.
# Files named *_avx2.cpp / *_avx512.cpp are x86-only and left out of ARM builds; *_neon.cpp are
# ARM-only and left out of x86 builds (ISA_EXCLUDE, applied to every source list).
ifndef MTC_CROSS_MK
MTC_CROSS_MK := 1

ARCH ?= $(shell uname -m)
ifeq ($(ARCH),x86_64)
MTC_ARM :=
else ifeq ($(ARCH),aarch64)
MTC_ARM := aarch64
CROSS_PREFIX ?= aarch64-linux-gnu-
ISA_ARCH_FLAGS :=
QEMU ?= qemu-aarch64-static
else ifeq ($(ARCH),armv7)
MTC_ARM := armv7
CROSS_PREFIX ?= arm-linux-gnueabihf-
ISA_ARCH_FLAGS := -march=armv7-a -mfpu=neon -mfloat-abi=hard
QEMU ?= qemu-arm-static
else
$(error ARCH=$(ARCH): supported are x86_64 (default), aarch64, armv7)
endif

ifneq ($(MTC_ARM),)
# When the host is itself this ARCH, the native compiler is used (no prefix, no emulator).
ifeq ($(shell uname -m),$(ARCH))
CROSS_PREFIX :=
QEMU :=
endif
CXX := $(CROSS_PREFIX)g++
CC := $(CROSS_PREFIX)gcc
BUILD := build-$(MTC_ARM)
CXXFLAGS += $(ISA_ARCH_FLAGS)
CFLAGS += $(ISA_ARCH_FLAGS)
LDFLAGS += $(ISA_ARCH_FLAGS)
ISA_EXCLUDE := %_avx2.cpp %_avx512.cpp
ISA_neon :=
# qemu-user reads the target's shared libraries from here (dynamic builds).
QEMU_LD_PREFIX ?= /usr/$(patsubst %-,%,$(CROSS_PREFIX))
else
ISA_EXCLUDE := %_neon.cpp
endif

endif  # MTC_CROSS_MK
