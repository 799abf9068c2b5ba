# mk/people.mk — several people per frame (capture/people.h, docs/people.md).
#   make bench        adds bench-people: `mtc capture --max-people 1/2/3/5` on vtest.avi at 640x480,
#                     fps, thread CPU per frame, people per frame and peak RSS
#                     (tools/people_eval/bench_people.sh)
BENCH_TARGETS += bench-people

.PHONY: bench-people
bench-people: $(MTC) $(CAPTURE_MODELS)
	bash tools/people_eval/bench_people.sh $(MTC)
