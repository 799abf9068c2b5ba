# mk/bench_nn.mk — `make bench` table of the network engine against TensorFlow.js wasm.
#
# bench-nn: installs the pinned @tensorflow/tfjs(+backend-wasm)@4.22.0 into tools/bench/
# (ignored node_modules), times every net with tfjs-wasm at 1 thread (tools/bench/tfjs_bench.js,
# median of BENCH_NN_ITERS), then times ours at 1 and 2 threads in the same run
# (build/bench_nn, tools/bench/bench_nn.cpp) and prints the table. BENCH_NN_PROFILE=1 adds
# per-layer kernel timings.

BENCH_NN := $(BUILD)/bench_nn
BENCH_NN_SRC := tools/bench/bench_nn.cpp tools/bench/peak_avx2.cpp tools/bench/peak_avx512.cpp
BENCH_NN_OBJ := $(BENCH_NN_SRC:%.cpp=$(BUILD)/obj/%.o)
BENCH_NN_NETS ?= blazepose-full handlandmark-full facemesh blazepose-lite blazepose-heavy \
                 blazepose-detector handlandmark-lite handdetect
BENCH_NN_ITERS ?= 20
BENCH_TARGETS += bench-nn

$(BENCH_NN): $(BENCH_NN_OBJ) $(LIB)
	$(CXX) $(LDFLAGS) $^ $(LDLIBS) -o $@

tools/bench/node_modules/.mtc-installed: tools/bench/package.json
	cd tools/bench && npm install --no-audit --no-fund --loglevel=error
	@touch $@

.PHONY: bench-nn
# (models through a sub-make: mk/nn.mk defines their rule only when the goal asks for models)
bench-nn: $(BENCH_NN) tools/bench/node_modules/.mtc-installed
	$(MAKE) --no-print-directory models
	@mkdir -p $(BUILD)/bench
	node tools/bench/tfjs_bench.js "$$(bash tools/assets.sh models-dir)" --threads 1 \
	  --iters $(BENCH_NN_ITERS) $(BENCH_NN_NETS) > $(BUILD)/bench/tfjs_wasm.txt
	$(BENCH_NN) --models models --tfjs $(BUILD)/bench/tfjs_wasm.txt --iters $(BENCH_NN_ITERS) \
	  $(if $(filter 1,$(BENCH_NN_PROFILE)),--profile) $(BENCH_NN_NETS)

-include $(BENCH_NN_OBJ:.o=.d)
