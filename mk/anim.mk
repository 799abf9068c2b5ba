# mk/anim.mk — animation outputs: the VMC receiver test (tests/test_anim.cpp runs
# tools/vmc_check/check.js, which decodes mtc's stream with npm `osc`, pinned by its
# package-lock.json; node_modules is ignored by git). Nothing here is linked into mtc.
VMC_CHECK_OSC := tools/vmc_check/node_modules/osc/package.json
TEST_PREREQS += $(VMC_CHECK_OSC)

$(VMC_CHECK_OSC): tools/vmc_check/package.json tools/vmc_check/package-lock.json
	cd tools/vmc_check && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

.PHONY: vmc-check
vmc-check: $(VMC_CHECK_OSC)
