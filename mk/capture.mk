# mk/capture.mk — `mtc capture` (src/capture, src/app/cmd_capture.cpp), the embedding library
# (include/mtc.h, src/capi) and its example, the demo and the end-to-end bench.
#   make build/examples/capture_example   C program linking $(LIB) (tests/test_capture.cpp runs it)
#   make demo       (top-level: deps + all + models) then demo-capture: messi5.jpg and the first
#                   300 frames of franck.mp4 (ffmpeg -> Y4M pipe, --upper-body) into demo_out/
#   make bench      adds bench-capture: end-to-end frames/s at 640x480, 1 and 2 threads
CAPTURE_EXAMPLE := $(BUILD)/examples/capture_example
CAPTURE_NETS := blazepose-detector-holistic blazepose-full handlandmark-full facemesh movenet-multipose
CAPTURE_MODELS := $(CAPTURE_NETS:%=models/%.mtcnet) models/body.mtcmodel
TEST_PREREQS += $(MTC) $(CAPTURE_EXAMPLE) $(CAPTURE_MODELS)
DEMO_TARGETS += demo-capture
BENCH_TARGETS += bench-capture

$(BUILD)/obj/examples/%.o: examples/%.c include/mtc.h
	@mkdir -p $(dir $@)
	$(CC) -Iinclude -std=c99 $(OPT) -Wall -Wextra -c $< -o $@
# A C program linking the C++ library: the C++ driver brings libstdc++.
$(CAPTURE_EXAMPLE): $(BUILD)/obj/examples/capture_example.o $(LIB) $(EXTRA_MTC_OBJ)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $^ $(LDLIBS) -o $@

DEMO_OUT ?= demo_out
DEMO_FRAMES ?= 300
.PHONY: demo-capture bench-capture
demo-capture: $(MTC) $(CAPTURE_MODELS)
	bash tools/capture_demo.sh $(MTC) $(DEMO_OUT) $(DEMO_FRAMES)

bench-capture: $(MTC) $(CAPTURE_MODELS)
	bash tools/capture_bench.sh $(MTC)
