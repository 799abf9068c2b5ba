# mk/measure.mk — stage 1 (src/measure/) rules.
#   models the measure tests need (converted by weights_tool; mk/nn.mk owns the general rule;
#   models/blazepose-detector-holistic.mtcnet has its own rule below)
#   make bench-measure   tracked-frame speed, 1 and 2 threads, beside MediaPipe Holistic's time
#   make eval-measure    agreement with MediaPipe Holistic on the stills and 100 franck.mp4 frames
#   make holistic-peer   rerun the MediaPipe Holistic reference (rewrites fixtures/holistic/)
#   make compare-nets    our TFJS nets vs the .tflite files Holistic runs (weights, shapes)
MEASURE_NETS := blazepose-detector blazepose-full handlandmark-full facemesh
MEASURE_MODELS := $(MEASURE_NETS:%=models/%.mtcnet) models/blazepose-detector-holistic.mtcnet
MODEL_FILES += $(MEASURE_MODELS)
TEST_PREREQS += $(MEASURE_MODELS)
BENCH_TARGETS += bench-measure

ifeq ($(wildcard mk/nn.mk),)
# until mk/nn.mk provides it: TFJS graph model -> .mtcnet
models/%.mtcnet: $(WT)
	@mkdir -p models
	$(WT) convert "$$(tools/assets.sh models-dir)/$*.json" -o $@
endif

# The person detector MediaPipe Holistic runs: our blazepose-detector graph with the weights of
# pose_detection.tflite from npm @mediapipe/holistic@0.5.1675471629 (tools/assets.sh 'holistic'),
# mapped layer by layer by tools/holistic_peer/detector_weights.py (python3), then converted.
HOLISTIC_DET_DIR := $(BUILD)/holistic_detector
models/blazepose-detector-holistic.mtcnet: $(WT) tools/holistic_peer/detector_weights.py
	@mkdir -p models $(HOLISTIC_DET_DIR)
	tools/assets.sh file holistic_solution_packed_assets_loader.js >/dev/null
	python3 tools/holistic_peer/detector_weights.py \
	  "$$(dirname "$$(tools/assets.sh file holistic_solution_packed_assets.data)")" \
	  "$$(tools/assets.sh models-dir)" $(HOLISTIC_DET_DIR)
	$(WT) convert $(HOLISTIC_DET_DIR)/blazepose-detector-holistic.json -o $@

.PHONY: bench-measure eval-measure holistic-peer compare-nets
bench-measure: $(MTC) $(MEASURE_MODELS)
	bash tools/holistic_peer/bench.sh $(MTC)

eval-measure: $(MTC) $(MEASURE_MODELS)
	bash tools/holistic_peer/eval.sh $(MTC)
eval: eval-measure

holistic-peer:
	bash tools/holistic_peer/run.sh

compare-nets:
	tools/assets.sh file holistic_solution_packed_assets_loader.js >/dev/null
	python3 tools/holistic_peer/compare_nets.py \
	  "$$(dirname "$$(tools/assets.sh file holistic_solution_packed_assets.data)")" \
	  "$$(tools/assets.sh models-dir)" "$$(tools/assets.sh pkg holistic)"
