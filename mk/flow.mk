# mk/flow.mk — the OpenCV peer program for src/flow and `make bench` (bench-flow).
#
# tools/opencv_flow links Debian's libopencv-dev 4.6 and libmtc.a; it is never part of mtc.
#   make $(BUILD)/opencv_flow     build it (installs libopencv-dev through tools/deps.sh bench if
#                                 pkg-config cannot find opencv4)
#   make flow-golden              regenerate fixtures/flow/franck_cv_flow.mtcflow (tools/opencv_flow/make_golden.sh)
#   make bench-flow               our Farneback vs OpenCV's, single-threaded, 640x480, same run
OPENCV_FLOW := $(BUILD)/opencv_flow
OPENCV_LIBS := -lopencv_video -lopencv_imgproc -lopencv_imgcodecs -lopencv_core

$(OPENCV_FLOW): tools/opencv_flow/opencv_flow.cpp $(LIB)
	@pkg-config --exists opencv4 || bash tools/deps.sh bench
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) $$(pkg-config --cflags opencv4) $(CXXFLAGS) $< $(LIB) $(OPENCV_LIBS) $(LDFLAGS) -o $@

.PHONY: flow-golden bench-flow
flow-golden: $(OPENCV_FLOW)
	bash tools/opencv_flow/make_golden.sh $(OPENCV_FLOW)

bench-flow: $(OPENCV_FLOW)
	bash tools/opencv_flow/bench.sh $(OPENCV_FLOW)

BENCH_TARGETS += bench-flow
