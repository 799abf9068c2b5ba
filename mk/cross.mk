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
# GCC's notes that the ARM EABI passing of some std::vector iterators changed in GCC 7.1: every
# object of the build comes from one compiler, so nothing mixes the two conventions.
ifeq ($(MTC_ARM),armv7)
CXXFLAGS += -Wno-psabi
endif
CFLAGS += $(ISA_ARCH_FLAGS)
LDFLAGS += $(ISA_ARCH_FLAGS)
ISA_EXCLUDE := %_avx2.cpp %_avx512.cpp
ISA_neon :=
# GCC contracts a * b + c into one fused multiply-add on ARM (FMA is baseline there, not on
# x86-64). The crop warp's scalar pixel (measure/warp_impl.h, inline in geometry.cpp and in the
# test that compares it with the NEON row) must round like the x86-64 baseline and the NEON row,
# so those two files are compiled without contraction; so is render/texture.cpp, whose NEON
# lanes (stage 3's texture and synthetic image) promise its plain C++ paths' bytes.
ARM_NO_CONTRACT_OBJ := $(BUILD)/obj/src/measure/geometry.o $(BUILD)/obj/tests/test_measure.o \
  $(BUILD)/obj/src/render/texture.o
# qemu-user reads the target's shared libraries from here (dynamic builds).
QEMU_LD_PREFIX ?= /usr/$(patsubst %-,%,$(CROSS_PREFIX))
else
ISA_EXCLUDE := %_neon.cpp
endif

else  # second read (the mk/*.mk wildcard): rules, now that TESTS, MTC and the rest are defined

.PHONY: cross-deps test-arm
cross-deps:
	@bash tools/deps.sh cross

ifneq ($(MTC_ARM),)
$(ARM_NO_CONTRACT_OBJ): CXXFLAGS += -ffp-contract=off
ifeq ($(MTC_ARM),armv7)
# ARMv7 GCC lowers float vector code (the flow's GCC vector types) to NEON only under
# -funsafe-math-optimizations, because ARMv7 NEON flushes subnormals to zero. The NEON flow
# build takes it with the parts that would change the arithmetic turned back off (no
# reassociation, no reciprocals, signed zeros and trapping kept), so its operations are the
# scalar build's, in the same order; the flow test compares the two builds' bytes.
$(BUILD)/obj/src/flow/farneback_kernels_neon.o: CXXFLAGS += -funsafe-math-optimizations -fno-associative-math \
  -fno-reciprocal-math -fsigned-zeros -ftrapping-math
endif

# The ARM test subset (docs/arm.md): suites whose tests run inside the test binary and that have
# been run under emulation. capture, harden, io and embed start the ARM mtc or the C example as
# child processes, which a host shell cannot run without a binfmt_misc registration of qemu (a
# container has none); the cross-ISA capture check below runs the ARM mtc under qemu directly
# instead. fit, model, render and track also run in-process; render passes under qemu-aarch64
# (docs/arm.md), the others have not been run under emulation yet
# (ARM_TEST_SUITES=fit,model,render,track to try them).
ARM_TEST_SUITES ?= core,nn_kernels,flow,measure,nn
ARM_CAPTURE_FRAMES ?= 10
# Nets of the TFJS golden test (tests/test_nn.cpp, MTC_TEST_NETS); empty: all eight.
ARM_TEST_NETS ?=
# `make test ARCH=...`: models/ and the reference capture come from the host build (its
# weights_tool converts the nets natively); then the ARM tests under qemu and the capture check.
test-arm: deps cross-deps
	$(MAKE) ARCH=x86_64 STATIC= -j$(JOBS) build/mtc models
	$(MAKE) -j$(JOBS) $(MTC) $(TESTS)
	MTC_ROOT=$(CURDIR) QEMU_LD_PREFIX=$(QEMU_LD_PREFIX) MTC_TEST_NETS=$(ARM_TEST_NETS) \
	  bash tools/run_tests.sh $(QEMU) $(TESTS) -ts=$(ARM_TEST_SUITES) $(TEST_ARGS)
	QEMU=$(QEMU) QEMU_LD_PREFIX=$(QEMU_LD_PREFIX) bash tools/arm_capture_check.sh $(MTC) build/mtc $(ARM_CAPTURE_FRAMES)
endif

endif  # MTC_CROSS_MK
