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
