// core/thread_pool.h — a small fixed pool for data-parallel loops.
//
// Determinism contract: run(n, fn, ctx) calls fn for every task index in [0, n) exactly once, on
// some thread. Callers split work into tasks whose boundaries do not depend on the thread
// count (rows, tiles, channels), and each task writes only its own outputs, so results are
// bit-identical for any number of threads. Nothing here allocates after construction.
#pragma once
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace mtc {

class ThreadPool {
 public:
  using TaskFn = void (*)(void* ctx, int task);

  // threads >= 1; the calling thread is one of them, so threads - 1 workers are started.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return int(workers_.size()) + 1; }

  // Runs fn(ctx, i) for i in [0, n); returns when all are done. Not re-entrant.
  void run(int n, TaskFn fn, void* ctx);

  // Convenience wrapper for a lambda taking (int task); the lambda is passed by pointer, so no
  // allocation happens.
  template <class F>
  void parallel_for(int n, F&& f) {
    if (n <= 0) return;
    if (n == 1 || workers_.empty()) {
      for (int i = 0; i < n; ++i) f(i);
      return;
    }
    using Fn = typename std::remove_reference<F>::type;
    run(n, [](void* c, int i) { (*static_cast<Fn*>(c))(i); }, static_cast<void*>(&f));
  }

 private:
  void worker_loop();
  void drain();

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<uint64_t> generation_{0};
  std::atomic<int> next_{0};
  std::atomic<int> done_{0};
  std::atomic<int> active_{0};  // workers inside drain(); changed by workers only under mutex_ (+1)
  std::atomic<bool> stop_{false};
  int count_ = 0;
  TaskFn fn_ = nullptr;
  void* ctx_ = nullptr;
};

}  // namespace mtc
