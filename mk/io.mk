# mk/io.mk — io module extras: the Khronos glTF validator used by tests/test_io.cpp.
# `make test` installs it (npm, pinned by tools/validate_gltf/package-lock.json; node_modules is
# ignored by git). Nothing here is linked into mtc.
GLTF_VALIDATOR := tools/validate_gltf/node_modules/gltf-validator/package.json
TEST_PREREQS += $(GLTF_VALIDATOR)

$(GLTF_VALIDATOR): tools/validate_gltf/package.json tools/validate_gltf/package-lock.json
	cd tools/validate_gltf && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

.PHONY: gltf-validator
gltf-validator: $(GLTF_VALIDATOR)

# stb_image_write's JPEG encoder left-shifts negative ints (well defined since C++20, the same
# on GCC and Clang); UBSan's shift check is off for that one file only, so `make SAN=1` and
# `make fuzz` keep every other check on stb and on our code.
$(BUILD)/obj/src/io/stb_impl.o: CXXFLAGS += -fno-sanitize=shift
build-fuzz/obj/src/io/stb_impl.o: FUZZ_CXXFLAGS += -fno-sanitize=shift

# Blender (Debian, headless) imports the BVH and GLB in tests/test_io.cpp; the test setup
# installs it like the issue asks (tools/deps.sh is a no-op when it is present).
TEST_PREREQS += io-test-deps
.PHONY: io-test-deps
io-test-deps:
	@bash tools/deps.sh blender
