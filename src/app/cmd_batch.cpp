// app/cmd_batch.cpp — `mtc batch LIST -o ROOT`: a corpus of inputs, one `mtc capture` process per
// input, resumable and failure-isolated; `mtc batch --report ROOT` summarises a ROOT. File
// formats, output names and the status.json schema: batch/batch.h. README "Batch processing".
//
// Per input (NAME = batch::stable_name of its absolute path):
//   1. lock ROOT/.locks/NAME.lock (flock, non-blocking). Held elsewhere: another batch on the same
//      ROOT is doing this input; the batch goes on with the others and comes back to it at the end
//      (then, usually, finds it finished). Two batches (Slurm array tasks, GNU parallel jobs, two
//      users, a requeued task beside a leftover process of its first run) thus share a ROOT
//      safely, each input done once; the kernel drops a lock when its holders exit, however they
//      die.
//   2. ROOT/NAME/status.json decides: done or empty with the same options hash: skip; failed with
//      the same hash: skip unless --retry-failed; otherwise (absent, unreadable, other hash): run.
//   3. a stale ROOT/NAME.tmp/ (an abandoned run) is removed; the capture writes into a new one:
//      `/proc/self/exe capture INPUT -o ROOT/NAME.tmp --quiet --threads T [-- options] [line
//      options]`, a child process of this same binary with stdout+stderr in NAME.tmp/capture.log,
//      which also holds the lock (so the lock outlives a killed batch until its child is gone) and
//      gets SIGTERM if the batch dies (PR_SET_PDEATHSIG). A crash, an abort or the OOM killer ends
//      only that process; the batch records it as failed and goes on.
//   4. on exit: frames and frames with a person counted from params.jsonl, the state decided,
//      status.json written into NAME.tmp (atomic, fsync), the folder renamed to ROOT/NAME (a previous
//      ROOT/NAME is moved to ROOT/.trash/ first, then removed). A folder under its final name is
//      therefore always complete and has its status.json; NAME.tmp never counts as finished.
// Signals: the first SIGINT/SIGTERM stops launching and passes SIGTERM to the running captures,
// which finish their current frame, close their files and exit 130; their NAME.tmp folders stay
// as they are (never renamed), the next run redoes them. A second signal SIGKILLs the captures.
// A capture that exits 0 meanwhile is finished normally. A capture ended by SIGKILL (the OOM
// killer, or a user's kill -9) is failed and the batch goes on.
// Full disk: a capture that fails with "disk full", or a status.json / rename that fails, stops
// the batch (exit 1, the message names the path): ROOT cannot take more output, and marking those
// inputs failed would make a rerun skip them.
//
// Exit codes: 0 every input of the shard is finished (done, empty or failed: see the report),
// skipped as finished, or left to another batch holding its lock; 1 the batch could not go on
// (unreadable or invalid LIST, ROOT not writable or full); 2 usage; 130 interrupted (a SIGINT or
// SIGTERM to the batch, or to one of its captures: Slurm signals the job's processes, not
// always the batch first).
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "app/commands.h"
#include "batch/batch.h"
#include "io/file.h"

namespace {

using namespace mtc;

volatile sig_atomic_t g_signals = 0;  // count of SIGINT/SIGTERM received (set by the handler only)
volatile sig_atomic_t g_last_signal = 0;
extern "C" void batch_on_signal(int sig) {
  g_last_signal = sig;
  g_signals = g_signals + 1;
}

int usage() {
  std::fprintf(stderr,
               "usage: mtc batch LIST -o ROOT [options] [-- capture options for every input]\n"
               "       mtc batch --report ROOT [--json FILE]\n"
               "       mtc batch --name-of INPUT...\n"
               "  LIST            text file, one input per line: INPUT [capture options], or - for stdin;\n"
               "                  blank lines and lines starting with # are skipped\n"
               "  -o ROOT         output root: each input goes to ROOT/<name>/ (name: its basename and a\n"
               "                  hash of its absolute path) with the capture outputs, capture.log, status.json\n"
               "  --jobs J        captures at once (1..256, default 1)\n"
               "  --threads N     threads per capture (1..64, default 2)\n"
               "  --shard I/N     only the inputs whose 0-based index in LIST is I modulo N\n"
               "  --retry-failed  run again the inputs whose status is failed\n"
               "  --quiet         no line per finished input\n"
               "  --report ROOT   print done / empty / failed, frames, frames/s, the slowest and the failed\n"
               "                  inputs, and write them as JSON to ROOT/report.json (or --json FILE)\n"
               "  --name-of INPUT...  print the output folder name of each INPUT (as the batch names it from\n"
               "                  the current folder) and exit\n"
               "exit: 0 every input finished or skipped (failed inputs are in the report), 1 the batch could\n"
               "not go on (bad LIST, ROOT full or not writable), 2 usage, 130 interrupted\n");
  return 2;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool parse_int(const char* s, long lo, long hi, long* v) {
  char* end = nullptr;
  errno = 0;
  *v = std::strtol(s, &end, 10);
  return end != s && *end == 0 && errno == 0 && *v >= lo && *v <= hi;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

bool is_dir(const std::string& p) {
  struct stat sb;
  return ::stat(p.c_str(), &sb) == 0 && S_ISDIR(sb.st_mode);
}

// rm -rf PATH without a shell (paths come from LIST). True when PATH is gone.
bool remove_tree(const std::string& path) {
  struct stat sb;
  if (::lstat(path.c_str(), &sb) != 0) return errno == ENOENT;
  if (S_ISDIR(sb.st_mode)) {
    if (DIR* d = opendir(path.c_str())) {
      while (dirent* e = readdir(d)) {
        const std::string n = e->d_name;
        if (n == "." || n == "..") continue;
        remove_tree(path + "/" + n);
      }
      closedir(d);
    }
    return ::rmdir(path.c_str()) == 0;
  }
  return ::unlink(path.c_str()) == 0;
}

Status make_dir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || (errno == EEXIST && is_dir(path))) return Status::Ok();
  return Status::Error(io::io_error_message(path, "creating the folder", errno));
}

void fsync_dir(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

std::string signal_text(int sig) {
  std::string s = "killed by signal " + std::to_string(sig);
  if (const char* d = strsignal(sig)) s += std::string(" (") + d + ")";
  if (sig == SIGKILL) s += ": out of memory (the OOM killer) or killed from outside";
  return s;
}

struct Running {
  const batch::Item* item = nullptr;
  pid_t pid = -1;
  int lock_fd = -1;
  double t0 = 0;
  std::string tmp;  // ROOT/NAME.tmp
};

struct Batch {
  std::string root, exe;
  std::vector<std::string> global;  // capture options for every input (after --)
  int threads = 2, jobs = 1;
  bool retry_failed = false, quiet = false;
  size_t total = 0, finished = 0;
  int n_done = 0, n_empty = 0, n_failed = 0, n_skipped = 0, n_busy = 0, n_abandoned = 0;
  std::string fatal;  // set when ROOT cannot take more output
  std::vector<Running> running;

  void say(const char* what, const batch::Item& it, const std::string& detail) const {
    if (quiet) return;
    std::fprintf(stderr, "mtc batch: [%zu/%zu] %-8s %s (%s)%s%s\n", finished, total, what, it.name.c_str(),
                 it.input.c_str(), detail.empty() ? "" : ": ", detail.c_str());
  }

  enum Outcome { kStarted, kSkipped, kBusy, kFatal };
  // Steps 1-3 of the header. kBusy: another batch holds the input's lock (the caller comes back
  // to it); kFatal: ROOT failed (fatal set).
  Outcome start(const batch::Item& it, bool first_try) {
    const std::string lock_path = root + "/.locks/" + it.name + ".lock";
    const int fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
      fatal = io::io_error_message(lock_path, "opening the lock file", errno);
      return kFatal;
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd);
      if (first_try) {
        ++n_busy;
        say("busy", it, "another batch on this ROOT is running it; coming back to it at the end");
      }
      return kBusy;
    }
    std::vector<std::string> opts = global;
    opts.insert(opts.end(), it.options.begin(), it.options.end());
    const std::string hash = batch::options_hash(global, it.options);
    const std::string final_dir = root + "/" + it.name;
    batch::InputStatus old;
    const Status rst = batch::read_status(final_dir + "/status.json", &old);
    std::string why;
    if (rst.ok() && old.options_hash != hash) {
      why = "options changed (hash " + old.options_hash + " -> " + hash + ")";
    } else if (rst.ok() && (old.state == "done" || old.state == "empty" || !retry_failed)) {
      ::close(fd);
      ++finished;
      ++n_skipped;
      say("skip", it, old.state + (old.state == "failed" ? " before (--retry-failed runs it again)" : ""));
      return kSkipped;
    } else if (rst.ok()) {
      why = "retrying a failed input";
    } else if (is_dir(final_dir)) {
      why = "status unreadable, run again: " + rst.message();
    }
    Running r;
    r.item = &it;
    r.lock_fd = fd;
    r.tmp = final_dir + ".tmp";
    remove_tree(r.tmp);  // abandoned by a killed run: we hold the lock, nobody writes it
    remove_tree(root + "/.trash/" + it.name);
    Status st = make_dir(r.tmp);
    const std::string log_path = r.tmp + "/capture.log";
    const int log_fd = st.ok() ? ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644) : -1;
    if (st.ok() && log_fd < 0) st = Status::Error(io::io_error_message(log_path, "opening", errno));
    if (!st.ok()) {
      fatal = st.message();
      ::close(fd);
      return kFatal;
    }
    if (!why.empty() && !quiet) std::fprintf(stderr, "mtc batch: %s: %s\n", it.name.c_str(), why.c_str());
    std::vector<std::string> args = {exe, "capture", it.input, "-o", r.tmp, "--quiet", "--threads", std::to_string(threads)};
    args.insert(args.end(), opts.begin(), opts.end());
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(&a[0]);
    argv.push_back(nullptr);
    const pid_t parent = ::getpid();
    r.t0 = now_s();
    const pid_t pid = ::fork();
    if (pid == 0) {
      // The child: only async-signal-safe calls until exec.
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (::getppid() != parent) ::_exit(130);  // the batch died before prctl
      const int null_fd = ::open("/dev/null", O_RDONLY);
      if (null_fd >= 0) ::dup2(null_fd, 0);
      ::dup2(log_fd, 1);
      ::dup2(log_fd, 2);
      ::fcntl(fd, F_SETFD, 0);  // this capture holds the input's lock too
      struct sigaction sa;
      std::memset(&sa, 0, sizeof sa);
      sa.sa_handler = SIG_DFL;
      sigaction(SIGINT, &sa, nullptr);
      sigaction(SIGTERM, &sa, nullptr);
      ::execv(exe.c_str(), argv.data());
      static const char msg[] = "mtc capture: could not start the capture process (exec failed)\n";
      if (::write(2, msg, sizeof msg - 1) < 0) {
      }
      ::_exit(127);
    }
    ::close(log_fd);
    if (pid < 0) {
      fatal = std::string("fork failed: ") + std::strerror(errno);
      ::close(fd);
      return kFatal;
    }
    r.pid = pid;
    running.push_back(r);
    return kStarted;
  }

  // Step 4 for the process that ended with wait status WS and usage RU.
  void finish(const Running& r, int ws, const struct rusage& ru) {
    const batch::Item& it = *r.item;
    ++finished;
    const double wall = now_s() - r.t0;
    const int code = WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws);
    const bool stopping = g_signals > 0 || !fatal.empty();
    const bool interrupted =
        (WIFEXITED(ws) && code == 130) || (WIFSIGNALED(ws) && (WTERMSIG(ws) == SIGTERM || WTERMSIG(ws) == SIGINT));
    const std::string log = slurp(r.tmp + "/capture.log");
    std::string err = batch::capture_error(log);
    if (interrupted || (stopping && WIFSIGNALED(ws) && WTERMSIG(ws) == SIGKILL)) {
      // A capture stopped by SIGTERM/SIGINT that the batch did not send: the job is being
      // stopped (Slurm's scancel and requeue signal the job's processes, the batch's children
      // first), so the batch stops too.
      if (!stopping) {
        g_last_signal = WIFSIGNALED(ws) ? WTERMSIG(ws) : SIGTERM;
        g_signals = 1;
      }
      ++n_abandoned;
      say("stopped", it, std::string("left as ") + it.name + ".tmp, not finished" +
                             (stopping ? "" : " (the capture was signalled from outside: stopping the batch)"));
      ::close(r.lock_fd);
      return;
    }
    if (code == 1 && err.find("disk full") != std::string::npos) {
      fatal = "ROOT is full: " + err + " (" + it.name + ".tmp left unfinished)";
      ++n_abandoned;
      ::close(r.lock_fd);
      return;
    }
    batch::InputStatus s;
    s.input = it.input;
    s.name = it.name;
    s.options = global;
    s.options.insert(s.options.end(), it.options.begin(), it.options.end());
    s.options_hash = batch::options_hash(global, it.options);
    s.mtc_version = batch::kMtcVersion;
    s.wall_s = wall;
    s.cpu_s = double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
    s.max_rss_mb = double(ru.ru_maxrss) / 1024.0;
    s.threads = threads;
    s.exit_code = code;
    const Status cst = batch::count_frames(r.tmp + "/params.jsonl", &s.frames, &s.frames_with_person);
    if (code == 0 && !cst.ok()) {
      s.state = "failed";
      s.error = cst.message();
    } else if (code == 0 && s.frames == 0) {
      s.state = "failed";
      s.error = "the capture wrote no frames";
    } else if (code == 0) {
      s.state = s.frames_with_person > 0 ? "done" : "empty";
    } else {
      s.state = "failed";
      if (WIFSIGNALED(ws))
        s.error = signal_text(WTERMSIG(ws));
      else if (code == 2)
        s.error = "mtc capture refused the options: " + (err.empty() ? std::string("(see capture.log)") : err);
      else
        s.error = err.empty() ? "mtc capture exited with " + std::to_string(code) + " (see capture.log)" : err;
    }
    const std::string text = batch::status_json(s);
    Status st = io::write_file_atomic(r.tmp + "/status.json", text.data(), text.size());
    const std::string final_dir = root + "/" + it.name, trash = root + "/.trash/" + it.name;
    if (st.ok()) {
      fsync_dir(r.tmp);
      if (is_dir(final_dir) && ::rename(final_dir.c_str(), trash.c_str()) != 0)
        st = Status::Error(io::io_error_message(final_dir, "moving the previous result aside", errno));
    }
    if (st.ok() && ::rename(r.tmp.c_str(), final_dir.c_str()) != 0)
      st = Status::Error(io::io_error_message(r.tmp, "renaming to its final name", errno));
    if (!st.ok()) {
      fatal = st.message();
      ++n_abandoned;
      ::close(r.lock_fd);
      return;
    }
    fsync_dir(root);
    remove_tree(trash);
    ::close(r.lock_fd);
    char detail[256];
    std::snprintf(detail, sizeof detail, "%lld frames, %lld with a person, %.1f s, %.2f frames/s",
                  (long long)s.frames, (long long)s.frames_with_person, wall, wall > 0 ? s.frames / wall : 0.0);
    std::string d = detail;
    if (s.state == "failed") {
      ++n_failed;
      d += "; " + s.error;
    } else if (s.state == "empty") {
      ++n_empty;
      d += "; nobody in it";
    } else {
      ++n_done;
    }
    say(s.state.c_str(), it, d);
  }

  // Waits for one capture to end (polling, so a signal is seen within 50 ms even between checks);
  // with POLL, returns after one 50 ms step if none has.
  void reap_one(bool poll = false) {
    int sent_term = -1;
    for (;;) {
      if (g_signals > 0 && sent_term != int(g_signals)) {
        const int sig = g_signals > 1 ? SIGKILL : SIGTERM;
        for (const Running& r : running) ::kill(r.pid, sig);
        sent_term = int(g_signals);
      }
      int ws = 0;
      struct rusage ru;
      std::memset(&ru, 0, sizeof ru);
      const pid_t pid = ::wait4(-1, &ws, WNOHANG, &ru);
      if (pid > 0) {
        for (size_t i = 0; i < running.size(); ++i) {
          if (running[i].pid != pid) continue;
          const Running r = running[i];
          running.erase(running.begin() + long(i));
          finish(r, ws, ru);
          break;
        }
        return;
      }
      struct timespec ts = {0, 50 * 1000 * 1000};
      if (pid < 0 && errno == ECHILD) {
        running.clear();
        if (poll) ::nanosleep(&ts, nullptr);
        return;
      }
      ::nanosleep(&ts, nullptr);
      if (poll) return;
    }
  }
};

int report(const std::string& root, const std::string& json_path) {
  batch::Report r;
  Status st = batch::make_report(root, &r);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc batch: %s\n", st.message().c_str());
    return 1;
  }
  std::fputs(batch::report_table(r).c_str(), stdout);
  const std::string path = json_path.empty() ? root + "/report.json" : json_path;
  const std::string json = batch::report_json(r);
  st = io::write_file_atomic(path, json.data(), json.size());
  if (!st.ok()) {
    std::fprintf(stderr, "mtc batch: %s\n", st.message().c_str());
    return 1;
  }
  std::printf("wrote %s\n", path.c_str());
  return 0;
}

int run(int argc, char** argv) {
  Batch b;
  std::string list, report_root, json_path;
  long shard_i = 0, shard_n = 1, v = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "mtc batch: %s needs a value\n", a.c_str());
        return nullptr;
      }
      return argv[++i];
    };
    const char* x = nullptr;
    if (a == "--") {
      for (++i; i < argc; ++i) {
        const std::string g = argv[i];
        if (g == "-o" || g == "--threads" || g == "--quiet") {
          std::fprintf(stderr, "mtc batch: %s after --: the batch sets it (-o ROOT, --threads N)\n", g.c_str());
          return 2;
        }
        b.global.push_back(g);
      }
    } else if (a == "-o") {
      if (!(x = val())) return usage();
      b.root = x;
    } else if (a == "--report") {
      if (!(x = val())) return usage();
      report_root = x;
    } else if (a == "--json") {
      if (!(x = val())) return usage();
      json_path = x;
    } else if (a == "--jobs" || a == "--threads") {
      if (!(x = val())) return usage();
      const long hi = a == "--jobs" ? 256 : 64;
      if (!parse_int(x, 1, hi, &v)) {
        std::fprintf(stderr, "mtc batch: %s %s: expected an integer in [1, %ld]\n", a.c_str(), x, hi);
        return 2;
      }
      (a == "--jobs" ? b.jobs : b.threads) = int(v);
    } else if (a == "--shard") {
      if (!(x = val())) return usage();
      const char* slash = std::strchr(x, '/');
      const std::string si = slash ? std::string(x, slash) : std::string();
      if (!slash || !parse_int(slash + 1, 1, 1000000, &shard_n) || !parse_int(si.c_str(), 0, shard_n - 1, &shard_i)) {
        std::fprintf(stderr, "mtc batch: --shard %s: expected I/N with 0 <= I < N\n", x);
        return 2;
      }
    } else if (a == "--name-of") {
      char cwd[4096];
      if (i + 1 >= argc || !::getcwd(cwd, sizeof cwd)) return usage();
      for (++i; i < argc; ++i) std::printf("%s\n", batch::stable_name(batch::absolute_path(argv[i], cwd)).c_str());
      return 0;
    } else if (a == "--retry-failed") {
      b.retry_failed = true;
    } else if (a == "--quiet") {
      b.quiet = true;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (a.size() > 1 && a[0] == '-') {
      std::fprintf(stderr, "mtc batch: unknown option %s (capture options for every input go after --)\n", a.c_str());
      return usage();
    } else if (list.empty()) {
      list = a;
    } else {
      std::fprintf(stderr, "mtc batch: more than one LIST (%s, %s)\n", list.c_str(), a.c_str());
      return usage();
    }
  }
  if (!report_root.empty()) {
    if (!list.empty() || !b.root.empty()) {
      std::fprintf(stderr, "mtc batch: --report ROOT takes no LIST or -o\n");
      return usage();
    }
    return report(report_root, json_path);
  }
  if (list.empty() || b.root.empty()) return usage();

  std::string text;
  if (list == "-") {
    text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
    if (std::cin.bad()) {
      std::fprintf(stderr, "mtc batch: -: cannot read the list from stdin\n");
      return 1;
    }
  } else {
    std::vector<uint8_t> bytes;
    if (is_dir(list)) {
      std::fprintf(stderr, "mtc batch: %s: is a folder; LIST is a text file of inputs, one per line\n", list.c_str());
      return 1;
    }
    const Status st = io::read_file(list, 64u << 20, &bytes);
    if (!st.ok()) {
      std::fprintf(stderr, "mtc batch: cannot read the list: %s\n", st.message().c_str());
      return 1;
    }
    text.assign(bytes.begin(), bytes.end());
  }
  char cwd[4096];
  if (!::getcwd(cwd, sizeof cwd)) {
    std::fprintf(stderr, "mtc batch: cannot read the current folder: %s\n", std::strerror(errno));
    return 1;
  }
  std::vector<batch::Item> items;
  Status st = batch::parse_list(text, list == "-" ? "stdin" : list, cwd, &items);
  if (!st.ok()) {
    std::fprintf(stderr, "mtc batch: %s\n", st.message().c_str());
    return 1;
  }
  char exe[4096];
  const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  b.exe = n > 0 ? "/proc/self/exe" : argv[0];  // the link itself: a rebuilt binary is not picked up midway
  for (const char* d : {"", "/.locks", "/.trash"}) {
    st = make_dir(b.root + d);
    if (!st.ok()) {
      std::fprintf(stderr, "mtc batch: %s\n", st.message().c_str());
      return 1;
    }
  }
  std::vector<const batch::Item*> mine;
  for (size_t i = 0; i < items.size(); ++i)
    if (long(i % size_t(shard_n)) == shard_i) mine.push_back(&items[i]);
  b.total = mine.size();

  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = batch_on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  const double t0 = now_s();
  // First pass: every input of the shard; inputs another batch is running are kept for the
  // second pass, which retries their locks (every 50 ms, reaping meanwhile) until that batch has
  // finished or left them, so an exit 0 means every input of the shard is finished.
  std::vector<const batch::Item*> busy;
  for (const batch::Item* it : mine) {
    while (int(b.running.size()) >= b.jobs) b.reap_one();
    if (g_signals > 0 || !b.fatal.empty()) break;
    const Batch::Outcome o = b.start(*it, true);
    if (o == Batch::kFatal) break;
    if (o == Batch::kBusy) busy.push_back(it);
  }
  for (size_t k = 0; k < busy.size() && g_signals == 0 && b.fatal.empty();) {
    while (int(b.running.size()) >= b.jobs) b.reap_one();
    if (g_signals > 0 || !b.fatal.empty()) break;
    const Batch::Outcome o = b.start(*busy[k], false);
    if (o == Batch::kFatal) break;
    if (o == Batch::kBusy)
      b.reap_one(true);
    else
      ++k;
  }
  while (!b.running.empty()) {
    if (!b.fatal.empty() && g_signals == 0) g_signals = 1;  // stop the others: ROOT takes no more
    b.reap_one();
  }
  const double wall = now_s() - t0;
  char waited[96] = "";
  if (b.n_busy > 0) std::snprintf(waited, sizeof waited, " (%d after waiting for another batch)", b.n_busy);
  std::fprintf(stderr,
               "mtc batch: shard %ld/%ld, %zu of %zu inputs: %d done, %d empty, %d failed, %d skipped as finished "
               "before%s, %d stopped unfinished; %.1f s\n",
               shard_i, shard_n, b.total, items.size(), b.n_done, b.n_empty, b.n_failed, b.n_skipped, waited,
               b.n_abandoned, wall);
  if (!b.fatal.empty()) {
    std::fprintf(stderr, "mtc batch: stopped: %s\n", b.fatal.c_str());
    return 1;
  }
  if (g_signals > 0) {
    std::fprintf(stderr, "mtc batch: interrupted by signal %d; unfinished inputs stay NAME.tmp and run again next time\n",
                 int(g_last_signal));
    return 130;
  }
  return 0;
}

mtc::app::Registrar reg{"batch", "a LIST of inputs -> ROOT/<name>/ each, resumable, one capture process per input",
                        &run};

}  // namespace
