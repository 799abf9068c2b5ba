// core/timing.h — the clocks mtc's per-stage timings read (milliseconds, double).
//   now_ms()         steady clock (wall time, monotonic; arbitrary origin)
//   ms_since(t0)     steady-clock milliseconds since t0
//   thread_cpu_ms()  CPU time of the calling thread (CLOCK_THREAD_CPUTIME_ID)
//   process_cpu_ms() CPU time of the whole process, all threads (CLOCK_PROCESS_CPUTIME_ID)
// Diagnostics only: nothing that mtc outputs depends on them.
#pragma once
#include <time.h>

#include <chrono>

namespace mtc {

using SteadyClock = std::chrono::steady_clock;

inline double ms_since(SteadyClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - t0).count();
}
inline double now_ms() {
  return std::chrono::duration<double, std::milli>(SteadyClock::now().time_since_epoch()).count();
}
inline double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}
inline double process_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

}  // namespace mtc
