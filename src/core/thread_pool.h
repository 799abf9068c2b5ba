// core/thread_pool.h — a small fixed pool for data-parallel loops.
//
// Determinism contract: run(n, fn, ctx) calls fn for every task index in [0, n) exactly once, on
// some thread. Callers split work into tasks whose boundaries do not depend on the thread
// count (rows, tiles, channels), and each task writes only its own outputs, so results are
// bit-identical for any number of threads. Nothing here allocates after construction.
//
// Guests: a thread that is not one of the pool's (capture/pipeline.h: one pipeline stage's thread
// while it waits for the other stage) may serve the pool's jobs like a worker, through serve().
// A pool must be told at start-up (allow_guests()) so that run() publishes every job even when
// it has no workers of its own. Results do not change: tasks are still the callers'.
#pragma once
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/status.h"

namespace mtc {

class ThreadPool {
 public:
  using TaskFn = void (*)(void* ctx, int task);

  // threads >= 1; the calling thread is one of them, so threads - 1 workers are started. A worker
  // that cannot be started (thread limit, no memory for its stack) ends the start-up: the pool
  // then has the workers started so far (it still works, with fewer threads) and status() says
  // which thread could not be had and why. Nothing is thrown.
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return int(workers_.size()) + 1; }
  // Ok when every requested worker started; otherwise the reason (see the constructor).
  const Status& status() const { return status_; }

  // Runs fn(ctx, i) for i in [0, n); returns when all are done. Not re-entrant.
  void run(int n, TaskFn fn, void* ctx);

  // Start-up, before any run(): jobs are published for guests even with no workers.
  void allow_guests() { guests_ = true; }
  bool guests_allowed() const { return guests_; }
  // Called by a thread outside the pool: runs tasks of the pool's jobs until DONE() is true.
  // DONE is checked under the pool's lock between jobs (not inside a task); whoever makes it
  // true must then call wake_guests(). Not for a thread that is inside run() of this pool.
  template <class Pred>
  void serve(Pred&& done) {
    uint64_t seen = 0;  // joins the job in progress, if any
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_.load() || done() || generation_.load() != seen; });
        if (stop_.load() || done()) return;
        seen = generation_.load();
        active_.fetch_add(1, std::memory_order_acq_rel);
      }
      drain();
      active_.fetch_sub(1, std::memory_order_acq_rel);
    }
  }
  // Wakes the threads in serve() to re-check their DONE.
  void wake_guests() {
    { std::lock_guard<std::mutex> lock(mutex_); }
    wake_.notify_all();
  }

  // Convenience wrapper for a lambda taking (int task); the lambda is passed by pointer, so no
  // allocation happens.
  template <class F>
  void parallel_for(int n, F&& f) {
    if (n <= 0) return;
    if (n == 1 || (workers_.empty() && !guests_)) {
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
  bool guests_ = false;
  Status status_;
  int count_ = 0;
  TaskFn fn_ = nullptr;
  void* ctx_ = nullptr;
};

}  // namespace mtc
