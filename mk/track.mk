# mk/track.mk — stage 3 (src/track, paper Sec. 3.4) evaluation and speed.
#   $(BUILD)/track_eval   tools/track_eval (libmtc.a + the BVH reader of weights_tool/); not part of mtc
#   make eval-track       synthetic video with ground truth (CMU 01_03 on the textured body model over
#                         a real photo): MPJPE and acceleration error with and without tracking, in
#                         both measurement modes (gt: noisy ground-truth measurements; net: stages 1-3)
#   make eval-track-video franck.mp4, first 300 frames, --upper-body: mean joint acceleration with and
#                         without tracking; overlays of the tracked run in $(TRACK_VIDEO_OUT)/track/overlay/
#   make eval-track-bars  every accuracy bar of #6 in one table (tools/track_eval/bars.sh)
#   make bench-track      stage 3 per frame at 640x480, 2 threads (and the OpenCV Farneback peer)
TRACK_EVAL := $(BUILD)/track_eval
TRACK_EVAL_OBJ := $(BUILD)/obj/tools/track_eval/track_eval.o $(BUILD)/obj/weights_tool/body_assets.o

$(BUILD)/obj/tools/track_eval/track_eval.o: tools/track_eval/track_eval.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -Iweights_tool $(CXXFLAGS) -c $< -o $@
$(TRACK_EVAL): $(TRACK_EVAL_OBJ) $(LIB)
	$(CXX) $(TRACK_EVAL_OBJ) $(LIB) $(LDFLAGS) -o $@
-include $(BUILD)/obj/tools/track_eval/track_eval.d

TEST_PREREQS += $(TRACK_EVAL)

TRACK_BVH = $$(bash tools/assets.sh file 01_03.bvh)
TRACK_BG = $$(bash tools/assets.sh file building.jpg)  # a real photo with nobody in it (the body net must find ours)
TRACK_VIDEO_OUT ?= $(BUILD)/track_video

.PHONY: eval-track eval-track-video eval-track-bars bench-track
eval-track: $(TRACK_EVAL) $(CAPTURE_MODELS)
	$(TRACK_EVAL) synth --bvh $(TRACK_BVH) --background $(TRACK_BG) --mode gt --frames 150
	$(TRACK_EVAL) synth --bvh $(TRACK_BVH) --background $(TRACK_BG) --mode net --frames 150

eval-track-video: $(TRACK_EVAL) $(MTC) $(CAPTURE_MODELS)
	bash tools/track_eval/franck.sh $(MTC) $(TRACK_EVAL) $(TRACK_VIDEO_OUT)

# every accuracy bar of #6 in one table (synthetic seeds 1-3, franck 0-299, 288-587, 640x480);
# TRACK_ARGS / XT_* / BARS from the environment (tools/track_eval/bars.sh)
eval-track-bars: $(TRACK_EVAL) $(MTC) $(CAPTURE_MODELS)
	bash tools/track_eval/bars.sh $(MTC) $(TRACK_EVAL) build/track_bars

eval: eval-track eval-track-video

# stage 3 per frame at 640x480 on 2 threads (track::Tracker::refine on the synthetic 01_03 video:
# texture, synthetic image, flow, LM); the OpenCV Farneback peer of its flow is bench-flow (mk/flow.mk).
bench-track: $(TRACK_EVAL) $(OPENCV_FLOW) models/body.mtcmodel
	bash tools/track_eval/bench.sh $(TRACK_EVAL) $(OPENCV_FLOW)
BENCH_TARGETS += bench-track
