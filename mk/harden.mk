# mk/harden.mk — issue 8 (hostile input and faults) and the EMBED=1 checks of issue 7.
#   make bench          adds bench-rss: peak RSS of mtc capture, 100 vs 300 frames, 640x480 and
#                       1920x1080 with and without stage 3, --max-people 3 (tools/bench_rss.sh)
#   make valgrind       Valgrind memcheck over a 3-frame end-to-end capture (tools/valgrind_capture.sh)
#   make test-embed     builds build-embed/ (make EMBED=1: capture nets + body model linked in) and
#                       build-embed-lite/ (make EMBED=1 NETS=lite: the smallest footprint), prints the
#                       lite build's size (make size) and runs the "embed" test suite: both mtc
#                       capture and the C example from an empty folder with no models/, checked with
#                       strace for model file access
#   make test-san       the whole suite under ASan+UBSan (build-san/) against the models/ the
#                       normal build made. `make test SAN=1` does the same but, as models/ depend
#                       on $(WT), first reconverts every model with the sanitized weights_tool
#                       (build-body under ASan alone takes many minutes on 2 cores).
# .ci/run runs: make test, make test-san, make fuzz FUZZ_SECONDS=60, make test-embed.
BENCH_TARGETS += bench-rss
.PHONY: bench-rss valgrind test-embed test-san
bench-rss: $(MTC) $(CAPTURE_MODELS)
	bash tools/bench_rss.sh $(MTC)

valgrind: $(MTC) $(CAPTURE_MODELS)
	bash tools/deps.sh valgrind
	bash tools/valgrind_capture.sh $(MTC) 3

# Every program of the build dir the suite runs (TEST_PREREQS under $(BUILD)/: mtc, the C example,
# tools/track_eval, ...), rebuilt sanitized in build-san/. Expanded when the recipe runs, after
# every mk/*.mk has added its prerequisites.
SAN_TEST_PROGRAMS = $(patsubst $(BUILD)/%,build-san/%,$(filter $(BUILD)/%,$(TEST_PREREQS)))
test-san: $(CAPTURE_MODELS) $(MODEL_FILES) $(filter-out $(MTC) $(CAPTURE_EXAMPLE),$(TEST_PREREQS))
	$(MAKE) SAN=1 -j$(JOBS) build-san/mtc_tests $(SAN_TEST_PROGRAMS)
	MTC_ROOT=$(CURDIR) bash tools/run_tests.sh build-san/mtc_tests $(TEST_ARGS)

# The embed build's programs are made by a sub-make with EMBED=1 (its own build dir); the test
# binary of the normal build runs the embed suite against them.
# A first build-embed/ is seeded from build/obj: the objects are the same except those of sources
# that read MTC_EMBED (grep; today only src/nn/embedded.cpp), which are dropped and rebuilt; the
# dependency files are rewritten to the new paths so later header edits still rebuild them.
test-embed: $(TESTS) $(CAPTURE_MODELS)
	@if [ ! -d build-embed/obj ] && [ -d build/obj ]; then \
	  echo "test-embed: seeding build-embed/obj from build/obj"; mkdir -p build-embed && cp -a build/obj build-embed/ && \
	  find build-embed/obj -name '*.d' -exec sed -i 's#build/obj/#build-embed/obj/#g' {} + && \
	  for f in $$(grep -l MTC_EMBED $(LIB_SRC) $(APP_SRC)); do rm -f build-embed/obj/$${f%.cpp}.o; done; fi
	$(MAKE) EMBED=1 -j$(JOBS) build-embed/mtc build-embed/examples/capture_example
	@if [ ! -d build-embed-lite/obj ]; then echo "test-embed: seeding build-embed-lite/obj from build-embed/obj"; \
	  mkdir -p build-embed-lite && cp -a build-embed/obj build-embed-lite/ && rm -rf build-embed-lite/obj/build-embed && \
	  find build-embed-lite/obj -name '*.d' -exec sed -i 's#build-embed/obj/#build-embed-lite/obj/#g' {} +; fi
	$(MAKE) EMBED=1 NETS=lite -j$(JOBS) build-embed-lite/mtc
	$(MAKE) EMBED=1 NETS=lite size
	bash tools/deps.sh strace
	MTC_ROOT=$(CURDIR) MTC_EMBED_BIN=$(CURDIR)/build-embed MTC_EMBED_LITE_BIN=$(CURDIR)/build-embed-lite \
	  bash tools/run_tests.sh $(TESTS) -ts=embed

# mk/capture.mk (and this file) are read before mk/nn.mk appends the embedded weights to
# EXTRA_MTC_OBJ, so the C example's link line gets them by second expansion (the recipe links $^).
.SECONDEXPANSION:
$(CAPTURE_EXAMPLE): $$(EXTRA_MTC_OBJ)
