# mk/batch.mk — `mtc batch` (src/batch, src/app/cmd_batch.cpp: a LIST of inputs, one capture
# process each, resumable), its Slurm array script and GNU parallel recipe (README "Batch processing").
#   make test-slurm   a real single-node Slurm (Debian's slurmctld, slurmd, munge) in a temporary
#                     folder on 127.0.0.1, as root: an array of 3 shards over 7 clips (one corrupt),
#                     one task requeued midway, every status and output checked; then the GNU
#                     parallel recipe on the same LIST (tools/slurm/test_slurm.sh). .ci/run runs it.
#   make bench        adds bench-batch: 6 clips of 640x480, --jobs 1 --threads 2 against --jobs 2
#                     --threads 1 and a shell loop of mtc capture; frames/s, CPU, peak RSS
#                     (tools/batch_bench.sh)
# The unit and end-to-end tests of mtc batch are in tests/test_batch.cpp (make test, suite "batch").
BENCH_TARGETS += bench-batch
.PHONY: test-slurm bench-batch
test-slurm: $(MTC) $(CAPTURE_MODELS)
	bash tools/deps.sh slurm parallel
	bash tools/slurm/test_slurm.sh $(MTC)

bench-batch: $(MTC) $(CAPTURE_MODELS)
	bash tools/batch_bench.sh $(MTC)
