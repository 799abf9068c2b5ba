# mk/fuzz.mk — libFuzzer targets (issue 8). `make fuzz` builds every fuzz/fuzz_<name>.cpp with
# clang++ -fsanitize=fuzzer,address,undefined against the library modules in FUZZ_LIB_MODULES compiled the same way
# (own build dir build-fuzz/), then runs each for FUZZ_SECONDS (default 60) on its seed corpus
# fuzz/corpus/<name>/ (committed, small, real files: fuzz/make_corpus.sh remakes them) plus
# build-fuzz/corpus/<name>/ (new inputs the fuzzer finds; not committed). A crash leaves its
# input in build-fuzz/artifacts/ and fails the target.
#   make fuzz                        all targets, 60 s each
#   make fuzz FUZZ_SECONDS=600 FUZZ_TARGETS=avi
#   make fuzz-build                  build only
# A new target is just a new fuzz/fuzz_<name>.cpp (optional fuzz/<name>.dict, fuzz/corpus/<name>/,
# fuzz/<name>.flags: extra libFuzzer flags, e.g. -max_len for targets with big seeds).
# Needs Debian clang and libclang-rt-14-dev (tools/deps.sh fuzz).
FUZZ_CXX ?= clang++
FUZZ_SECONDS ?= 60
FUZZ_BUILD := build-fuzz
FUZZ_TARGETS ?= $(patsubst fuzz/fuzz_%.cpp,%,$(sort $(wildcard fuzz/fuzz_*.cpp)))
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_CXXFLAGS := -std=c++17 -O1 -g -Wall -Wextra -pthread $(FUZZ_SAN) -fsanitize=fuzzer-no-link
# Library modules compiled into the fuzz builds (a target that needs another module adds it
# here: prerequisites are expanded when this file is read, before later mk/*.mk files).
FUZZ_LIB_MODULES := core io nn model
FUZZ_LIB_SRC := $(filter $(patsubst %,src/%/%,$(FUZZ_LIB_MODULES)),$(LIB_SRC))
FUZZ_LIB_OBJ := $(FUZZ_LIB_SRC:%.cpp=$(FUZZ_BUILD)/obj/%.o)
FUZZ_LIB := $(FUZZ_BUILD)/libmtc_fuzz.a

$(FUZZ_BUILD)/obj/%_avx2.o: %_avx2.cpp
	@mkdir -p $(dir $@)
	$(FUZZ_CXX) $(CPPFLAGS) $(FUZZ_CXXFLAGS) $(ISA_avx2) -MMD -MP -c $< -o $@
$(FUZZ_BUILD)/obj/%_avx512.o: %_avx512.cpp
	@mkdir -p $(dir $@)
	$(FUZZ_CXX) $(CPPFLAGS) $(FUZZ_CXXFLAGS) $(ISA_avx512) -MMD -MP -c $< -o $@
$(FUZZ_BUILD)/obj/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(FUZZ_CXX) $(CPPFLAGS) $(FUZZ_CXXFLAGS) -MMD -MP -c $< -o $@

$(FUZZ_LIB): $(FUZZ_LIB_OBJ)
	rm -f $@ && ar rcs $@ $^

$(FUZZ_BUILD)/fuzz_%: $(FUZZ_BUILD)/obj/fuzz/fuzz_%.o $(FUZZ_LIB)
	$(FUZZ_CXX) $(FUZZ_SAN) -fsanitize=fuzzer -pthread $^ -o $@

.PHONY: fuzz-build fuzz-deps
fuzz-deps:
	@bash tools/deps.sh fuzz

fuzz-build: fuzz-deps
	$(MAKE) $(addprefix $(FUZZ_BUILD)/fuzz_,$(FUZZ_TARGETS))

# Each target: -max_total_time seconds, 10 s per-input timeout, 2 GiB RSS cap; a dictionary
# when fuzz/<name>.dict exists. Exit status is non-zero when any target found a crash.
fuzz: fuzz-build
	@rc=0; for t in $(FUZZ_TARGETS); do \
	  mkdir -p $(FUZZ_BUILD)/corpus/$$t $(FUZZ_BUILD)/artifacts; \
	  dict=; [ -f fuzz/$$t.dict ] && dict=-dict=fuzz/$$t.dict; \
	  seeds=; [ -d fuzz/corpus/$$t ] && seeds=fuzz/corpus/$$t; \
	  flags=; [ -f fuzz/$$t.flags ] && flags=$$(cat fuzz/$$t.flags); \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s"; \
	  if $(FUZZ_BUILD)/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	       -print_final_stats=1 $$dict $$flags \
	       -artifact_prefix=$(FUZZ_BUILD)/artifacts/$$t- $(FUZZ_BUILD)/corpus/$$t $$seeds \
	       > $(FUZZ_BUILD)/$$t.log 2>&1; then \
	    echo "fuzz: $$t clean ($$(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' $(FUZZ_BUILD)/$$t.log | grep -o '[0-9]*$$') runs, log $(FUZZ_BUILD)/$$t.log)"; \
	  else rc=1; echo "fuzz: $$t FAILED, see $(FUZZ_BUILD)/$$t.log"; tail -40 $(FUZZ_BUILD)/$$t.log; fi; \
	done; exit $$rc

-include $(FUZZ_LIB_OBJ:.o=.d) $(patsubst %,$(FUZZ_BUILD)/obj/fuzz/fuzz_%.d,$(FUZZ_TARGETS))
