#include "core/thread_pool.h"

#include <new>
#include <system_error>

#include <chrono>

namespace mtc {
namespace {
constexpr std::chrono::microseconds kSpin{300};  // a worker's spin for the next job before it sleeps
}  // namespace

ThreadPool::ThreadPool(int threads) {
  if (threads < 1) threads = 1;
  try {
    workers_.reserve(size_t(threads - 1));
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { worker_loop(); });
  } catch (const std::system_error& e) {
    status_ = Status::Errorf("cannot start worker thread %d of a pool of %d: %s (a process/thread limit, ulimit -u?)",
                             int(workers_.size()) + 2, threads, e.code().message().c_str());
  } catch (const std::bad_alloc&) {
    status_ = Status::Errorf("cannot start worker thread %d of a pool of %d: out of memory", int(workers_.size()) + 2,
                             threads);
  }
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
    generation_.fetch_add(1);
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::drain() {
  for (;;) {
    const int i = next_.fetch_add(1, std::memory_order_relaxed);
    if (i >= count_) return;
    fn_(ctx_, i);
    done_.fetch_add(1, std::memory_order_release);
  }
}

void ThreadPool::run(int n, TaskFn fn, void* ctx) {
  if (n <= 0) return;
  if ((workers_.empty() && !guests_) || n == 1) {
    for (int i = 0; i < n; ++i) fn(ctx, i);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // A worker that woke late for the previous job may still be leaving drain(); workers enter
    // drain() only while holding mutex_, so once this is zero under the lock none is inside.
    while (active_.load(std::memory_order_acquire) != 0) std::this_thread::yield();
    fn_ = fn;
    ctx_ = ctx;
    count_ = n;
    done_.store(0);
    next_.store(0);
    generation_.fetch_add(1, std::memory_order_release);
  }
  wake_.notify_all();
  drain();
  // Wait for tasks still running on workers (short spin, they are of similar size).
  while (done_.load(std::memory_order_acquire) < n) std::this_thread::yield();
}

void ThreadPool::worker_loop() {
  uint64_t seen = 0;
  for (;;) {
    // Spin briefly for a new generation (low latency between the many small ops of a net),
    // then sleep on the condition variable. The spin is bounded in time (kSpin), not in yields:
    // 20000 yields lasted 5-800 ms depending on the machine's load, so a worker spun through
    // nearly every serial stretch of its caller (stage 3: the LM's steps, the rasterization of a
    // round), burning a core for nothing. Gaps between jobs are mostly < 10 us (a net's ops, the
    // flow's band loops) or 100-300 us (between LM evaluations); longer ones now sleep.
    uint64_t g = generation_.load(std::memory_order_acquire);
    if (g == seen) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int spin = 0; g == seen; ++spin) {
        if ((spin & 15) == 15 && std::chrono::steady_clock::now() - t0 > kSpin) break;
        std::this_thread::yield();
        g = generation_.load(std::memory_order_acquire);
      }
    }
    if (g == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return generation_.load() != seen; });
      g = generation_.load();
    }
    if (stop_.load()) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);  // the job fields are stable while we hold it
      // The destructor may have bumped the generation since we looked: without this check we
      // would record its generation as seen and then wait forever for another one.
      if (stop_.load()) return;
      seen = generation_.load();
      active_.fetch_add(1, std::memory_order_acq_rel);
    }
    drain();
    active_.fetch_sub(1, std::memory_order_acq_rel);
  }
}

}  // namespace mtc
