// tests/test_batch.cpp — `mtc batch` (batch/batch.h, app/cmd_batch.cpp). The LIST rules, names,
// status.json and report formats directly; the command end to end by running the built mtc as a
// child process on tiny inputs (the fixture images, a few generated Y4M frames, 24 frames of
// franck.mp4): states done / empty / failed, skip on rerun, --retry-failed, a changed options
// hash, --shard, duplicate and colliding inputs, a corrupt input, a capture killed mid-run (the
// batch goes on), a batch stopped by SIGTERM (no folder under its final name is incomplete), two
// batches on one ROOT (every input done once), a full disk, --report.
#include <dirent.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include <doctest/doctest.h>

#include <algorithm>

#include "batch/batch.h"
#include "core/json.h"
#include "support.h"

namespace {
using mtc_test::bin_dir;
using mtc_test::mtc_bin;
using mtc_test::TmpDir;

using namespace mtc;
using mtc_test::run_sh;

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
void spit(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}
bool exists(const std::string& p) {
  struct stat sb;
  return ::stat(p.c_str(), &sb) == 0;
}
std::string sq(const std::string& s) { return "'" + s + "'"; }

std::string models_dir() {
  const std::string p = mtc_test::model_path("blazepose-full.mtcnet");
  mtc_test::model_path("body.mtcmodel");
  return p.substr(0, p.rfind('/'));
}
// `mtc batch ARGS` with the models found through MTC_MODELS (so no option enters the hash). The
// captures follow one person (`-- --max-people 1` unless ARGS give capture options): the counts
// and states below are one-person runs' (the default follows several: motion_<id>, people lines).
std::string batch_cmd(const std::string& args) {
  const bool capture_opts = args.find(" -- ") != std::string::npos;
  return "MTC_MODELS=" + sq(models_dir()) + " " + sq(mtc_bin()) + " batch " + args +
         (capture_opts ? "" : " -- --max-people 1");
}

// A Y4M file of FRAMES grey 64x48 frames (nobody in them); TRUNCATE cuts the last frame in half.
void write_grey_y4m(const std::string& path, int frames, bool truncate) {
  const int w = 64, h = 48, bytes = w * h * 3 / 2;
  std::string s = "YUV4MPEG2 W64 H48 F25:1 Ip A1:1 C420jpeg\n";
  for (int f = 0; f < frames; ++f) {
    s += "FRAME\n";
    s += std::string(size_t(f == frames - 1 && truncate ? bytes / 2 : bytes), char(100 + 20 * f));
  }
  spit(path, s);
}

// The first 24 frames of franck.mp4 (360x288, a person in every frame), made once per run.
std::string franck_clip() {
  static TmpDir* dir = new TmpDir;  // lives for the whole test run
  const std::string out = *dir / "franck24.y4m";
  if (exists(out)) return out;
  const std::string mp4 = mtc_test::asset_path("franck.mp4");
  REQUIRE(!mp4.empty());
  int rc = 0;
  const std::string msg = run_sh("ffmpeg -loglevel error -nostdin -y -i " + sq(mp4) +
                                     " -frames:v 24 -f yuv4mpegpipe -pix_fmt yuv420p " + sq(out),
                                 &rc);
  REQUIRE_MESSAGE(rc == 0, "ffmpeg failed (tools/deps.sh installs it): " << msg);
  return out;
}

batch::InputStatus status_of(const std::string& dir) {
  batch::InputStatus s;
  const Status st = batch::read_status(dir + "/status.json", &s);
  CHECK_MESSAGE(st.ok(), st.message());
  return s;
}

std::string name_of(const std::string& path) {
  char cwd[4096];
  REQUIRE(getcwd(cwd, sizeof cwd) != nullptr);
  return batch::stable_name(batch::absolute_path(path, cwd));
}

// Entries of DIR (no dot files).
std::set<std::string> entries(const std::string& dir) {
  std::set<std::string> v;
  if (DIR* d = opendir(dir.c_str())) {
    while (dirent* e = readdir(d))
      if (e->d_name[0] != '.') v.insert(e->d_name);
    closedir(d);
  }
  return v;
}

// Every folder of ROOT under a final name (not NAME.tmp) has a readable status.json and, when it
// says done or empty, the capture's outputs.
void check_final_folders_complete(const std::string& root) {
  for (const std::string& n : entries(root)) {
    const std::string d = root + "/" + n;
    struct stat sb;
    if (::stat(d.c_str(), &sb) != 0 || !S_ISDIR(sb.st_mode)) continue;
    if (n.size() > 4 && n.substr(n.size() - 4) == ".tmp") continue;
    batch::InputStatus s;
    const Status st = batch::read_status(d + "/status.json", &s);
    CHECK_MESSAGE(st.ok(), d << ": " << st.message());
    if (st.ok() && s.state != "failed")
      for (const char* f : {"params.jsonl", "joints.csv"})
        CHECK_MESSAGE(exists(d + "/" + f), d << " is marked " << s.state << " without " << f);
    // the one person's motion.bvh / .glb (--max-people 1), or with the default (several people)
    // motion_<id>.bvh / .glb per person found, the first id 0; none where nobody was found
    if (st.ok() && s.state == "done")
      for (const std::string ext : {".bvh", ".glb"})
        CHECK_MESSAGE((exists(d + "/motion" + ext) || exists(d + "/motion_0" + ext)),
                      d << " is marked done without motion" << ext << " or motion_0" << ext);
  }
}

// Starts `mtc batch ARGS` in the background (stderr + stdout to LOG); returns its pid.
pid_t spawn_batch(const std::vector<std::string>& args, const std::string& log) {
  const std::string bin = mtc_bin(), models = models_dir();
  std::vector<std::string> a = {bin, "batch"};
  a.insert(a.end(), args.begin(), args.end());
  if (std::find(args.begin(), args.end(), "--") == args.end())  // one person, as batch_cmd
    a.insert(a.end(), {"--", "--max-people", "1"});
  std::vector<char*> argv;
  for (std::string& s : a) argv.push_back(&s[0]);
  argv.push_back(nullptr);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    setenv("MTC_MODELS", models.c_str(), 1);
    FILE* f = std::freopen(log.c_str(), "w", stderr);
    if (f) dup2(fileno(stderr), 1);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}
int wait_rc(pid_t pid) {
  int ws = 0;
  if (waitpid(pid, &ws, 0) != pid) return -1;
  return WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws);
}
void sleep_ms(int ms) {
  struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
  nanosleep(&ts, nullptr);
}
// Lines of FILE that end with '\n'.
int whole_lines(const std::string& file) {
  const std::string t = slurp(file);
  int n = 0;
  for (char c : t) n += c == '\n';
  return n;
}
// Polls (10 ms steps, at most TIMEOUT_S) until PRED holds.
template <class F>
bool wait_for(F pred, double timeout_s) {
  for (int i = 0; i < int(timeout_s * 100); ++i) {
    if (pred()) return true;
    sleep_ms(10);
  }
  return pred();
}
int count_of(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

}  // namespace

TEST_SUITE("batch") {

TEST_CASE("batch LIST words: blanks split, quotes and backslashes keep them") {
  std::vector<std::string> w;
  REQUIRE(batch::split_words("  a.mp4   --upper-body\t--fps 25 ", &w).ok());
  CHECK(w == std::vector<std::string>{"a.mp4", "--upper-body", "--fps", "25"});
  REQUIRE(batch::split_words("'my clip.mp4' \"b \\\"c\\\".y4m\" d\\ e ''", &w).ok());
  CHECK(w == std::vector<std::string>{"my clip.mp4", "b \"c\".y4m", "d e", ""});
  CHECK(!batch::split_words("'open", &w).ok());
  CHECK(!batch::split_words("a\\", &w).ok());
}

TEST_CASE("batch names: absolute, normalised, sanitized basename + hash of the full path") {
  CHECK(batch::absolute_path("x/./y/../clip.mp4", "/data/in") == "/data/in/x/clip.mp4");
  CHECK(batch::absolute_path("//a///b/", "/c") == "/a/b");
  CHECK(batch::absolute_path("../../..", "/c") == "/");
  const std::string a = batch::stable_name("/data/day 1/Clip #3.mp4");
  CHECK(a.substr(0, 8) == "Clip__3-");
  CHECK(a.size() == 8 + 8);
  CHECK(a == batch::stable_name("/data/day 1/Clip #3.mp4"));
  CHECK(a != batch::stable_name("/data/day 2/Clip #3.mp4"));  // same basename, other folder
  CHECK(batch::stable_name("/x/.hidden").substr(0, 8) == "_hidden-");
  CHECK(batch::stable_name("/x/" + std::string(100, 'a') + ".y4m").size() == 40 + 1 + 8);
  // FNV-1a-64 test vectors (the reference's published values)
  CHECK(batch::fnv1a64("") == 0xcbf29ce484222325ull);
  CHECK(batch::fnv1a64("a") == 0xaf63dc4c8601ec8cull);
  CHECK(batch::fnv1a64("foobar") == 0x85944171f73967e8ull);
}

TEST_CASE("batch LIST: comments, options, and the refusals naming the line") {
  std::vector<batch::Item> items;
  Status st = batch::parse_list("# corpus\n\na.y4m\n  b/c.mp4 --upper-body --fps 25\n", "L", "/w", &items);
  REQUIRE_MESSAGE(st.ok(), st.message());
  REQUIRE(items.size() == 2);
  CHECK(items[0].line == 3);
  CHECK(items[0].abs_path == "/w/a.y4m");
  CHECK(items[1].line == 4);
  CHECK(items[1].options == std::vector<std::string>{"--upper-body", "--fps", "25"});
  CHECK(items[1].name == batch::stable_name("/w/b/c.mp4"));

  st = batch::parse_list("a.y4m\nx/../a.y4m\n", "L", "/w", &items);
  CHECK(!st.ok());
  CHECK_MESSAGE(st.message().find("L:2: duplicate input x/../a.y4m (the same file as line 1") == 0, st.message());
  st = batch::parse_list("a.y4m\n--upper-body b.y4m\n", "L", "/w", &items);
  CHECK_MESSAGE(st.message().find("L:2: '--upper-body': the input comes first") == 0, st.message());
  st = batch::parse_list("a.y4m -o out\n", "L", "/w", &items);
  CHECK_MESSAGE(st.message().find("L:1: -o is set by mtc batch") == 0, st.message());
  st = batch::parse_list("-\n", "L", "/w", &items);
  CHECK_MESSAGE(st.message().find("L:1: input '-' (stdin) cannot be batched") == 0, st.message());
  st = batch::parse_list("a.y4m '\n", "L", "/w", &items);
  CHECK_MESSAGE(st.message().find("L:1: unterminated ' quote") == 0, st.message());
}

TEST_CASE("batch LIST: two paths with the same name (a 32-bit hash collision) are refused") {
  // A birthday search over /c/<i>/clip.y4m for two paths whose names agree: same basename, so
  // the same high 32 bits of the path hash (the first pair is near i = 118000).
  std::unordered_map<uint32_t, int> seen;
  seen.reserve(1 << 20);
  std::string p1, p2;
  for (int i = 0; i < 400000 && p2.empty(); ++i) {
    const std::string p = "/c/" + std::to_string(i) + "/clip.y4m";
    auto r = seen.emplace(uint32_t(batch::fnv1a64(p) >> 32), i);
    if (!r.second) {
      p1 = "/c/" + std::to_string(r.first->second) + "/clip.y4m";
      p2 = p;
    }
  }
  REQUIRE_MESSAGE(!p2.empty(), "no collision among 400k paths (the first is at 118246)");
  REQUIRE(batch::stable_name(p1) == batch::stable_name(p2));
  std::vector<batch::Item> items;
  const Status st = batch::parse_list("x.y4m\n" + p1 + "\n" + p2 + "\n", "L", "/w", &items);
  REQUIRE(!st.ok());
  CHECK_MESSAGE(st.message().find("L:3: name collision: " + p2 + " and " + p1 + " (line 2) both map to output folder " +
                                  batch::stable_name(p1)) == 0,
                st.message());
}

TEST_CASE("batch status.json: written, read back, hash follows the options") {
  batch::InputStatus s;
  s.input = "in \"q\".y4m";
  s.name = "in__q_-01234567";
  s.options = {"--upper-body", "--fps", "25"};
  s.options_hash = batch::options_hash({"--upper-body"}, {"--fps", "25"});
  s.state = "failed";
  s.error = "x: truncated\nat frame 3";
  s.mtc_version = batch::kMtcVersion;
  s.frames = 3;
  s.frames_with_person = 2;
  s.wall_s = 1.5;
  s.cpu_s = 2.25;
  s.max_rss_mb = 80.5;
  s.threads = 2;
  s.exit_code = 1;
  TmpDir d;
  spit(d / "status.json", batch::status_json(s));
  batch::InputStatus r;
  const Status st = batch::read_status(d / "status.json", &r);
  REQUIRE_MESSAGE(st.ok(), st.message());
  CHECK(r.input == s.input);
  CHECK(r.options == s.options);
  CHECK(r.options_hash == s.options_hash);
  CHECK(r.state == "failed");
  CHECK(r.error == s.error);
  CHECK(r.frames == 3);
  CHECK(r.frames_with_person == 2);
  CHECK(r.wall_s == 1.5);
  CHECK(r.max_rss_mb == 80.5);
  Json j;
  REQUIRE(Json::parse_file(d / "status.json", &j).ok());
  CHECK(j.find("fps")->as_double() == 2.0);
  // the split between the batch's and the line's options is part of the hash
  CHECK(batch::options_hash({"--upper-body"}, {}) != batch::options_hash({}, {"--upper-body"}));
  CHECK(batch::options_hash({}, {"--fps", "25"}) != batch::options_hash({}, {"--fps25"}));
  CHECK(batch::options_hash({}, {}) == batch::options_hash({}, {}));
  spit(d / "status.json", "{\"schema\": \"mtc.batch.status/1\", \"state\": \"done\"}");
  CHECK(!batch::read_status(d / "status.json", &r).ok());
}

TEST_CASE("mtc batch: done / empty / failed, rerun skips, --retry-failed, changed options, --report") {
  TmpDir d;
  const std::string img = mtc_test::repo_path("fixtures/images/grace_hopper.jpg");
  const std::string sky = mtc_test::repo_path("fixtures/images/sky.png");
  write_grey_y4m(d / "grey.y4m", 3, false);
  write_grey_y4m(d / "cut.y4m", 3, true);  // corrupt: ends inside its third frame
  spit(d / "list", "# four inputs\n" + img + "\n" + sky + " --upper-body\n" + d / "grey.y4m" + "\n" + d / "cut.y4m" +
                       "\n");
  const std::string root = d / "root";
  int rc = -1;
  std::string out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --threads 1 --jobs 2"), &rc);
  REQUIRE_MESSAGE(rc == 0, out);
  const std::string n_img = name_of(img), n_sky = name_of(sky), n_grey = name_of(d / "grey.y4m"),
                    n_cut = name_of(d / "cut.y4m");
  CHECK(entries(root) == std::set<std::string>{n_img, n_sky, n_grey, n_cut});
  check_final_folders_complete(root);
  batch::InputStatus s = status_of(root + "/" + n_img);
  CHECK(s.state == "done");
  CHECK(s.frames == 1);
  CHECK(s.frames_with_person == 1);
  CHECK(s.exit_code == 0);
  CHECK(s.threads == 1);
  CHECK(s.wall_s > 0);
  CHECK(s.max_rss_mb > 1);
  CHECK(s.mtc_version == batch::kMtcVersion);
  CHECK(s.error.empty());
  s = status_of(root + "/" + n_sky);
  CHECK(s.state == "empty");
  CHECK(s.options == std::vector<std::string>{"--max-people", "1", "--upper-body"});  // batch_cmd's, then the line's
  s = status_of(root + "/" + n_grey);
  CHECK(s.state == "empty");
  CHECK(s.frames == 3);
  CHECK(s.frames_with_person == 0);
  s = status_of(root + "/" + n_cut);
  CHECK(s.state == "failed");
  CHECK(s.exit_code == 1);
  CHECK(s.frames == 2);  // the frames before the cut were processed and written
  CHECK_MESSAGE(s.error.find("cut.y4m") != std::string::npos, s.error);
  CHECK_MESSAGE(s.error.find("truncated") != std::string::npos, s.error);
  CHECK(exists(root + "/" + n_cut + "/capture.log"));

  // rerun: everything finished is skipped and left as it was
  const std::string before = slurp(root + "/" + n_img + "/status.json") + slurp(root + "/" + n_cut + "/status.json");
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root)), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(count_of(out, "] skip ") == 4, out);
  CHECK(slurp(root + "/" + n_img + "/status.json") + slurp(root + "/" + n_cut + "/status.json") == before);

  // --retry-failed: only the failed input runs again
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --retry-failed --threads 1"), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(count_of(out, "] skip ") == 3, out);
  CHECK_MESSAGE(count_of(out, "] failed   " + n_cut) == 1, out);

  // the LIST line of the image changes its options: it alone runs again
  spit(d / "list", img + " --no-face\n" + sky + " --upper-body\n" + d / "grey.y4m" + "\n" + d / "cut.y4m" + "\n");
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --threads 1"), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(count_of(out, "] skip ") == 3, out);
  CHECK_MESSAGE(out.find(n_img + ": options changed") != std::string::npos, out);
  CHECK_MESSAGE(count_of(out, "] done     " + n_img) == 1, out);
  s = status_of(root + "/" + n_img);
  CHECK(s.state == "done");
  CHECK(s.options == std::vector<std::string>{"--max-people", "1", "--no-face"});
  CHECK(s.options_hash == batch::options_hash({"--max-people", "1"}, {"--no-face"}));
  check_final_folders_complete(root);
  CHECK(entries(root).size() == 4);  // the previous result was replaced, nothing left beside it

  // --report: the table and ROOT/report.json agree with the status files
  out = run_sh(sq(mtc_bin()) + " batch --report " + sq(root), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK_MESSAGE(out.find("inputs 4: done 1, empty 2, failed 1") != std::string::npos, out);
  CHECK_MESSAGE(out.find("frames 7 (1 with a person)") != std::string::npos, out);
  CHECK_MESSAGE(out.find("failed inputs:\n  " + n_cut) != std::string::npos, out);
  Json j;
  Status st = Json::parse_file(root + "/report.json", &j);
  REQUIRE_MESSAGE(st.ok(), st.message());
  int64_t v = 0;
  CHECK((j.find("done")->as_int64(&v) && v == 1));
  CHECK((j.find("empty")->as_int64(&v) && v == 2));
  CHECK((j.find("failed")->as_int64(&v) && v == 1));
  CHECK((j.find("frames")->as_int64(&v) && v == 7));
  REQUIRE(j.find("failed_inputs")->size() == 1);
  CHECK(j.find("failed_inputs")->items()[0].find("name")->as_string() == n_cut);
  CHECK(j.find("failed_inputs")->items()[0].find("error")->as_string().find("truncated") != std::string::npos);
  CHECK(j.find("slowest")->size() == 4);
  CHECK(j.find("frames_per_s")->as_double() > 0);
}

TEST_CASE("mtc batch: --shard I/N splits the LIST, the LIST may come on stdin") {
  TmpDir d;
  std::string list;
  std::vector<std::string> names;
  for (int i = 0; i < 5; ++i) {
    const std::string p = d / ("g" + std::to_string(i) + ".y4m");
    write_grey_y4m(p, 2, false);
    list += p + "\n";
    names.push_back(name_of(p));
  }
  spit(d / "list", list);
  const std::string root = d / "root";
  int rc = -1;
  std::string out = run_sh("cat " + sq(d / "list") + " | " + batch_cmd("- -o " + sq(root) + " --shard 1/2 --threads 1"), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(entries(root) == std::set<std::string>{names[1], names[3]});
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --shard 0/2 --threads 1 --jobs 2"), &rc);
  CHECK_MESSAGE(rc == 0, out);
  CHECK(entries(root) == std::set<std::string>(names.begin(), names.end()));
  CHECK_MESSAGE(out.find("shard 0/2, 3 of 5 inputs: 0 done, 3 empty") != std::string::npos, out);
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --shard 2/2"), &rc);
  CHECK(rc == 2);
  CHECK_MESSAGE(out.find("--shard 2/2: expected I/N with 0 <= I < N") != std::string::npos, out);
}

TEST_CASE("mtc batch: an unreadable LIST, a duplicate input, a bad line stop it before anything runs") {
  TmpDir d;
  int rc = -1;
  std::string out = run_sh(batch_cmd(sq(d / "nolist") + " -o " + sq(d / "root")), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("cannot read the list: " + d / "nolist") != std::string::npos, out);
  out = run_sh(batch_cmd(sq(d.path) + " -o " + sq(d / "root")), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("is a folder") != std::string::npos, out);
  write_grey_y4m(d / "g.y4m", 2, false);
  spit(d / "list", d / "g.y4m\n" + d.path + "/./g.y4m\n");
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(d / "root")), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find(d / "list:2: duplicate input") != std::string::npos, out);
  CHECK(!exists(d / "root"));
  spit(d / "list", d / "g.y4m --threads 4\n");
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(d / "root")), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find("list:1: --threads is set by mtc batch") != std::string::npos, out);
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(d / "root") + " --frobnicate"), &rc);
  CHECK(rc == 2);
  out = run_sh(sq(mtc_bin()) + " batch --report " + sq(d / "noroot"), &rc);
  CHECK(rc == 1);
  CHECK_MESSAGE(out.find(d / "noroot: cannot open the batch folder") != std::string::npos, out);
  out = run_sh(sq(mtc_bin()) + " batch --name-of " + sq(d / "g.y4m") + " " + sq(d.path + "/x/../g.y4m"), &rc);
  CHECK(rc == 0);
  CHECK(out == name_of(d / "g.y4m") + "\n" + name_of(d / "g.y4m") + "\n");
  // an option the capture refuses marks that input failed with capture's message
  spit(d / "list", d / "g.y4m --frobnicate\n");
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(d / "root")), &rc);
  CHECK_MESSAGE(rc == 0, out);
  const batch::InputStatus s = status_of(d / "root/" + name_of(d / "g.y4m"));
  CHECK(s.state == "failed");
  CHECK(s.exit_code == 2);
  CHECK_MESSAGE(s.error.find("unknown option --frobnicate") != std::string::npos, s.error);
}

TEST_CASE("mtc batch: a capture killed mid-run (SIGKILL, as the OOM killer does) fails alone") {
  TmpDir d;
  const std::string clip = franck_clip(), img = mtc_test::repo_path("fixtures/images/grace_hopper.jpg");
  spit(d / "list", clip + "\n" + img + "\n");
  const std::string root = d / "root", tmp = root + "/" + name_of(clip) + ".tmp";
  const pid_t pid = spawn_batch({d / "list", "-o", root, "--threads", "1"}, d / "log");
  // the capture of the clip is running once its params.jsonl has a whole line
  const bool started = wait_for([&] { return whole_lines(tmp + "/params.jsonl") >= 1; }, 60);
  CHECK(started);
  int rc = 0;
  const std::string child = run_sh("pgrep -P " + std::to_string(pid), &rc);
  CHECK_MESSAGE(rc == 0, "no capture process under the batch: " << child);
  if (rc == 0) kill(pid_t(std::atoi(child.c_str())), SIGKILL);
  rc = wait_rc(pid);
  const std::string log = slurp(d / "log");
  CHECK_MESSAGE(rc == 0, log);
  const batch::InputStatus s = status_of(root + "/" + name_of(clip));
  CHECK(s.state == "failed");
  CHECK(s.exit_code == 128 + SIGKILL);
  CHECK_MESSAGE(s.error.find("killed by signal 9") != std::string::npos, s.error);
  CHECK(s.frames >= 1);
  CHECK(s.frames < 24);
  CHECK(status_of(root + "/" + name_of(img)).state == "done");  // the batch went on
  check_final_folders_complete(root);
}

TEST_CASE("mtc batch: SIGTERM stops it, the unfinished input stays NAME.tmp, the next run completes it") {
  TmpDir d;
  const std::string clip = franck_clip();
  write_grey_y4m(d / "later.y4m", 2, false);
  spit(d / "list", clip + "\n" + d / "later.y4m\n");
  const std::string root = d / "root", name = name_of(clip), tmp = root + "/" + name + ".tmp";
  const pid_t pid = spawn_batch({d / "list", "-o", root, "--threads", "1"}, d / "log");
  const bool started = wait_for([&] { return whole_lines(tmp + "/params.jsonl") >= 1; }, 60);
  CHECK(started);
  kill(pid, SIGTERM);
  const int rc = wait_rc(pid);
  const std::string log = slurp(d / "log");
  CHECK_MESSAGE(rc == 130, log);
  CHECK_MESSAGE(log.find("stopped  " + name) != std::string::npos, log);
  CHECK(!exists(root + "/" + name));                     // never under its final name
  CHECK(!exists(root + "/" + name_of(d / "later.y4m")));  // not started after the signal
  CHECK(exists(tmp + "/params.jsonl"));
  CHECK(!exists(tmp + "/status.json"));
  check_final_folders_complete(root);
  int r2 = -1;
  std::string out = run_sh(sq(mtc_bin()) + " batch --report " + sq(root), &r2);
  CHECK_MESSAGE(out.find("incomplete (NAME.tmp) 1") != std::string::npos, out);
  // the next run removes the abandoned folder and does the input from the start
  out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(root) + " --threads 2"), &r2);
  CHECK_MESSAGE(r2 == 0, out);
  CHECK(!exists(tmp));
  const batch::InputStatus s = status_of(root + "/" + name);
  CHECK(s.state == "done");
  CHECK(s.frames == 24);
  CHECK(whole_lines(root + "/" + name + "/params.jsonl") == 24);
  check_final_folders_complete(root);
}

TEST_CASE("mtc batch: two batches on one ROOT at once share the work, each input done once") {
  TmpDir d;
  std::string list;
  for (int i = 0; i < 6; ++i) {
    write_grey_y4m(d / ("g" + std::to_string(i) + ".y4m"), 2, false);
    list += d / ("g" + std::to_string(i) + ".y4m") + "\n";
  }
  spit(d / "list", list);
  const std::string root = d / "root";
  const pid_t a = spawn_batch({d / "list", "-o", root, "--threads", "1"}, d / "log_a");
  const pid_t b = spawn_batch({d / "list", "-o", root, "--threads", "1"}, d / "log_b");
  CHECK(wait_rc(a) == 0);
  CHECK(wait_rc(b) == 0);
  const std::string logs = slurp(d / "log_a") + slurp(d / "log_b");
  CHECK_MESSAGE(count_of(logs, "] empty ") == 6, logs);  // each input ran in exactly one batch
  CHECK_MESSAGE(count_of(logs, "] skip ") == 6, logs);     // and was found finished by the other
  CHECK_MESSAGE(count_of(logs, "shard 0/1, 6 of 6 inputs") == 2, logs);
  CHECK(entries(root).size() == 6);
  check_final_folders_complete(root);
}

TEST_CASE("mtc batch: a ROOT on a full disk stops it with a message, nothing marked done (tmpfs, root only)") {
  if (geteuid() != 0) {
    MESSAGE("skipped: mounting a tmpfs needs root");
    return;
  }
  TmpDir d;
  const std::string mnt = d / "mnt";
  ::mkdir(mnt.c_str(), 0700);
  int rc = 0;
  const std::string m = run_sh("mount -t tmpfs -o size=200k tmpfs " + sq(mnt), &rc);
  if (rc != 0) {
    MESSAGE("skipped: cannot mount a tmpfs here: " << m);
    return;
  }
  struct Unmount {
    std::string p;
    ~Unmount() { std::system(("umount '" + p + "'").c_str()); }
  } um{mnt};
  const std::string img = mtc_test::repo_path("fixtures/images/grace_hopper.jpg");
  write_grey_y4m(d / "g.y4m", 2, false);
  spit(d / "list", img + "\n" + d / "g.y4m\n");  // motion.glb alone is 2.7 MB
  const std::string out = run_sh(batch_cmd(sq(d / "list") + " -o " + sq(mnt + "/root") + " --threads 1"), &rc);
  CHECK_MESSAGE(rc == 1, out);
  CHECK_MESSAGE(out.find("disk full") != std::string::npos, out);
  CHECK_MESSAGE(out.find("mtc batch: stopped: ") != std::string::npos, out);
  CHECK(!exists(mnt + "/root/" + name_of(img)));
  CHECK(!exists(mnt + "/root/" + name_of(d / "g.y4m")));  // not started once ROOT was full
  check_final_folders_complete(mnt + "/root");
}

}  // TEST_SUITE
