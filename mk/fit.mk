# mk/fit.mk — stage 2 (src/fit/) extras: the Ceres comparison (tools/ceres_compare, linked with
# Debian libceres-dev; never part of mtc), `make bench` (bench-fit) and `make eval` (eval-fit).
CERES_COMPARE := $(BUILD)/ceres_compare
CERES_LIBS := -lceres -lglog -lgflags -llapack -lblas -lpthread

$(CERES_COMPARE): tools/ceres_compare/ceres_compare.cpp $(LIB)
	@test -f /usr/include/ceres/ceres.h || { echo "ceres_compare needs Debian libceres-dev (apt-get install libceres-dev)"; exit 1; }
	$(CXX) $(CPPFLAGS) -Itools/ceres_compare $(CXXFLAGS) -MF $(BUILD)/ceres_compare.d $< $(LIB) $(LDFLAGS) $(CERES_LIBS) -o $@

.PHONY: bench-fit
bench-fit: $(CERES_COMPARE) models/body.mtcmodel
	$(CERES_COMPARE) --model models/body.mtcmodel
BENCH_TARGETS += bench-fit

# `make eval`: the 500-trial synthetic evaluation of stage 2 (tools/fit_eval), on the body model
# (models/body.mtcmodel, CMU held-out poses) and on the synthetic skeleton of fit/skeleton.h.
FIT_EVAL := $(BUILD)/fit_eval
$(FIT_EVAL): tools/fit_eval/fit_eval.cpp $(LIB)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) -MF $(BUILD)/fit_eval.d $< $(LIB) $(LDFLAGS) -o $@
.PHONY: eval-fit
eval-fit: $(FIT_EVAL) models/body.mtcmodel
	$(FIT_EVAL) --trials 500 --model models/body.mtcmodel
	$(FIT_EVAL) --trials 500
eval: eval-fit
