// nn/ops.h — the memory-bound ops of the graph executor (elementwise, AddN, activations, Pad,
// Mean, Concat, DepthToSpace). The compute kernels (convolutions, matmul, pooling, resize) are
// in nn/kernels.h.
//
// Data: float32, row-major, NHWC for rank-4 tensors; shapes as in nn/graph.h. Threads: work is
// cut into fixed chunks (kChunk elements, or whole rows/channels) independent of the pool size,
// and each output element is computed by exactly one task in a fixed order, so the results are
// bit-identical for any thread count. Nothing here allocates.
#pragma once
#include <cstddef>
#include <vector>

#include "core/thread_pool.h"
#include "nn/kernels.h"

namespace mtc {
namespace nn {
namespace ops {

constexpr size_t kChunk = 8192;  // elements per task for elementwise ops

// y = act(a + b) or act(a * b) (same element count N); PReLU slopes ALPHA per last-dimension
// channel (CHANNELS of them) when act == Prelu.
void binary(bool mul, Activation act, const float* alpha, int channels, const float* a, const float* b, float* y,
            size_t n, ThreadPool* pool);
// y = a (+|*) c with c broadcast: C == 1 (scalar), C == N (elementwise) or N % C == 0 (c over
// the last dimension, element i uses c[i % C]).
void binary_const(bool mul, Activation act, const float* alpha, int channels, const float* a, const float* c, size_t c_count, float* y, size_t n,
                  ThreadPool* pool);
// y = act(sum of K inputs, added left to right).
void add_n(Activation act, const float* alpha, int channels, const float* const* srcs, int k, float* y, size_t n, ThreadPool* pool);
// y = act(x); PReLU slopes are per last-dimension channel (CHANNELS of them).
void activation(Activation act, const float* alpha, int channels, const float* x, float* y, size_t n,
                ThreadPool* pool);
// Zero padding; PADS holds before/after per dimension (2 * rank ints). Rank <= 6.
void pad(const std::vector<int>& xs, const int* pads, const float* x, const std::vector<int>& ys, float* y,
         ThreadPool* pool);
// Mean over AXES of x (output layout = x with those axes removed, keep_dims or not: same bytes).
void mean(const std::vector<int>& xs, const std::vector<int>& axes, const float* x, float* y, ThreadPool* pool);
// Concatenation of K inputs along AXIS.
void concat(const float* const* srcs, const std::vector<int>* const* shapes, int k, int axis, float* y,
            ThreadPool* pool);
// TF DepthToSpace, NHWC, DCR order: y[h*b+i][w*b+j][c] = x[h][w][(i*b+j)*C'+c], C' = C/(b*b).
void depth_to_space(const std::vector<int>& xs, int block, const float* x, float* y, ThreadPool* pool);

}  // namespace ops
}  // namespace nn
}  // namespace mtc
