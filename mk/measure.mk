# mk/measure.mk — stage 1 (src/measure/) rules.
#   models the measure tests need (converted by weights_tool; mk/nn.mk owns the general rule)
#   make bench-measure   tracked-frame speed, 1 and 2 threads, beside MediaPipe Holistic's time
#   make eval-measure    agreement with MediaPipe Holistic on the stills and 100 franck.mp4 frames
#   make holistic-peer   rerun the MediaPipe Holistic reference (rewrites fixtures/holistic/)
MEASURE_NETS := blazepose-detector blazepose-full handlandmark-full facemesh
MEASURE_MODELS := $(MEASURE_NETS:%=models/%.mtcnet)
MODEL_FILES += $(MEASURE_MODELS)
TEST_PREREQS += $(MEASURE_MODELS)
BENCH_TARGETS += bench-measure

ifeq ($(wildcard mk/nn.mk),)
# until mk/nn.mk provides it: TFJS graph model -> .mtcnet
models/%.mtcnet: $(WT)
	@mkdir -p models
	$(WT) convert "$$(tools/assets.sh models-dir)/$*.json" -o $@
endif

.PHONY: bench-measure eval-measure holistic-peer
bench-measure: $(MTC) $(MEASURE_MODELS)
	bash tools/holistic_peer/bench.sh $(MTC)

eval-measure: $(MTC) $(MEASURE_MODELS)
	bash tools/holistic_peer/eval.sh $(MTC)
eval: eval-measure

holistic-peer:
	bash tools/holistic_peer/run.sh
