# mk/people.mk — several people per frame (capture/people.h, docs/people.md).
#   make bench        adds bench-people: `mtc capture --max-people 1/2/3/5` on vtest.avi at 640x480,
#                     fps, thread CPU per frame, people per frame and peak RSS
#                     (tools/people_eval/bench_people.sh)
BENCH_TARGETS += bench-people

.PHONY: bench-people
bench-people: $(MTC) $(CAPTURE_MODELS)
	bash tools/people_eval/bench_people.sh $(MTC)

#   $(BUILD)/people_eval  tools/people_eval (libmtc.a + tools/track_eval's renderer, the BVH reader
#                         of weights_tool/); not part of mtc
#   make eval-people      synthetic scenes with ground truth (2 and 3 bodies crossing and occluding):
#                         recall, precision, IDSW, per-person MPJPE, mixed joints
PEOPLE_EVAL := $(BUILD)/people_eval
PEOPLE_EVAL_OBJ := $(BUILD)/obj/tools/people_eval/people_eval.o $(BUILD)/obj/weights_tool/body_assets.o

$(BUILD)/obj/tools/people_eval/people_eval.o: tools/people_eval/people_eval.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -Iweights_tool $(CXXFLAGS) -c $< -o $@
$(PEOPLE_EVAL): $(PEOPLE_EVAL_OBJ) $(LIB)
	$(CXX) $(PEOPLE_EVAL_OBJ) $(LIB) $(LDFLAGS) -o $@
-include $(BUILD)/obj/tools/people_eval/people_eval.d

.PHONY: eval-people
eval-people: $(PEOPLE_EVAL) $(CAPTURE_MODELS)
	$(PEOPLE_EVAL) --bvh $(TRACK_BVH) --background $(TRACK_BG) --scene cross --frames 40
	$(PEOPLE_EVAL) --bvh $(TRACK_BVH) --background $(TRACK_BG) --scene three --frames 40

#   $(BUILD)/detect_list  tools/people_eval/detect_list.cpp: the person detector's detections on
#                         images (whole frame and tiled), for tools/people_eval/detections.sh
#   make eval-detections  the person detector against MoveNet MultiPose (TFJS) on vtest.avi frames,
#                         photos of several people and the synthetic scenes (tools/people_eval/detections.sh)
DETECT_LIST := $(BUILD)/detect_list
$(BUILD)/obj/tools/people_eval/detect_list.o: tools/people_eval/detect_list.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) -c $< -o $@
$(DETECT_LIST): $(BUILD)/obj/tools/people_eval/detect_list.o $(LIB)
	$(CXX) $< $(LIB) $(LDFLAGS) -o $@
-include $(BUILD)/obj/tools/people_eval/detect_list.d

.PHONY: eval-detections
eval-detections: $(DETECT_LIST) $(PEOPLE_EVAL) $(CAPTURE_MODELS)
	bash tools/people_eval/detections.sh $(DETECT_LIST) $(PEOPLE_EVAL)

#   models/movenet-multipose.mtcnet  MoveNet MultiPose converted up to its six heads (the graph's
#                         own decoding, top-k and gathers, is measure::movenet_decode in C++)
MOVENET_HEADS := StatefulPartitionedCall/Sigmoid,StatefulPartitionedCall/Sigmoid_1,StatefulPartitionedCall/kpt_regress_0/conv2d_8/BiasAdd,StatefulPartitionedCall/kpt_offset_0/conv2d_9/BiasAdd,StatefulPartitionedCall/box_scale_0/conv2d_5/BiasAdd,StatefulPartitionedCall/box_offset_0/conv2d_6/BiasAdd
models/movenet-multipose.mtcnet: $(WT)
	@mkdir -p models
	$(WT) convert "$$(tools/assets.sh models-dir)/movenet-multipose.json" -o $@ --dtype $(NN_DTYPE) --outputs $(MOVENET_HEADS)
MODEL_FILES += models/movenet-multipose.mtcnet
TEST_PREREQS += models/movenet-multipose.mtcnet
