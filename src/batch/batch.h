// batch/batch.h — the file formats and rules of `mtc batch` (app/cmd_batch.cpp runs the
// processes; this part is pure and unit-tested in tests/test_batch.cpp).
//
// LIST: one input per line, `INPUT [capture options...]` (the input first, then options passed to
// its `mtc capture` as they are, e.g. `clip.mp4 --upper-body --fps 25`); words split on blanks,
// '...' and "..." quote, a backslash escapes the next character; blank lines and lines starting
// with '#' are skipped. An input is anything `mtc capture` reads except "-" (stdin may carry the LIST itself).
//
// Output names: every input gets ROOT/<name>/ with name = <sanitized basename>-<8 hex digits>,
// the basename without its extension reduced to [A-Za-z0-9._-] (others become '_', at most 40
// characters, no leading '.'), the hex digits the high 32 bits of FNV-1a-64 of the input's
// absolute path (made absolute against the current directory and normalised lexically: "." and
// ".." components and repeated '/' removed, symlinks not resolved). So the name is stable across
// runs from the same directory and readable, and two inputs with the same basename in different
// folders get different names. Two lines with the same absolute path are a duplicate; two
// different paths with the same name (a 32-bit hash collision) are a collision; parse_list()
// refuses both, naming the two lines.
//
// status.json (schema kStatusSchema), written into the folder before it takes its final name:
//   "schema", "input" (as written in LIST), "name", "options" (array: the batch's capture options
//   then the line's), "options_hash" (16 hex digits, FNV-1a-64 of the options; see
//   options_hash()), "state" ("done": frames processed, a person in at least one; "empty": all
//   frames processed, nobody in any; "failed": see "error"), "frames" (lines of params.jsonl),
//   "frames_with_person", "wall_s" (seconds from start to exit of the capture process), "fps"
//   (frames / wall_s: processing rate, not the video's frame rate), "cpu_s" (user + system CPU
//   seconds of the capture process), "max_rss_mb" (its peak resident memory, MiB), "threads",
//   "exit_code" (the process's; 128 + N when killed by signal N), "error" (null unless failed),
//   "mtc_version".
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "mtc.h"

namespace mtc {
namespace batch {

constexpr const char* kMtcVersion = MTC_VERSION;  // include/mtc.h; written into status.json as "mtc_version"
constexpr const char* kStatusSchema = "mtc.batch.status/1";
constexpr const char* kReportSchema = "mtc.batch.report/1";

uint64_t fnv1a64(const std::string& s);
// PATH made absolute against CWD (itself absolute) and normalised lexically (see above).
std::string absolute_path(const std::string& path, const std::string& cwd);
// <sanitized basename>-<hash8> for an absolute path.
std::string stable_name(const std::string& abs_path);

// Splits one LIST line into words (quoting above). Error text names no file: the caller adds it.
Status split_words(const std::string& line, std::vector<std::string>* words);

struct Item {
  int line = 0;                      // 1-based line in LIST
  std::string input;                 // as written
  std::string abs_path;              // absolute_path(input, cwd)
  std::string name;                  // stable_name(abs_path)
  std::vector<std::string> options;  // the line's capture options
};

// Parses LIST text (LABEL names it in messages: "list.txt:7: ..."). Refuses "-" as an input,
// a line starting with an option, options the batch sets itself (-o, --threads, --quiet),
// duplicate inputs and name collisions.
Status parse_list(const std::string& text, const std::string& label, const std::string& cwd, std::vector<Item>* items);

// 16 hex digits: FNV-1a-64 over the words of GLOBAL then LINE, each followed by a 0 byte and the
// two lists separated by a 1 byte. --threads, --quiet and -o are never among them (the batch sets
// those and they do not change the output bytes).
std::string options_hash(const std::vector<std::string>& global, const std::vector<std::string>& line);

struct InputStatus {
  std::string input, name, options_hash, state, error, mtc_version;
  std::vector<std::string> options;
  int64_t frames = 0, frames_with_person = 0;
  double wall_s = 0, cpu_s = 0, max_rss_mb = 0;
  int threads = 0, exit_code = 0;
};

std::string status_json(const InputStatus& s);
Status read_status(const std::string& path, InputStatus* s);

// Counts the frames of a params.jsonl and those with a person (each line parsed as JSON): a
// one-person line is a frame, with "person": true or false; with several people the frame's
// "people" line is the frame, with a person when its id list is not empty.
// A missing file counts as 0 frames; an unterminated last line (a killed writer) is not counted.
Status count_frames(const std::string& params_path, int64_t* frames, int64_t* with_person);

// From a `mtc capture` log (its stderr): the lines that say why it failed ("mtc capture: X", not
// the summary, note or warning lines), joined with "; ". Empty when there are none.
std::string capture_error(const std::string& log);

// Everything under ROOT: the finished folders' status.json files and the temporary folders
// (NAME.tmp) of inputs that are running or were abandoned.
struct Report {
  std::string root;
  std::vector<InputStatus> inputs;      // every readable status.json, sorted by name
  std::vector<std::string> unreadable;  // "NAME: message" for folders whose status.json is bad
  std::vector<std::string> incomplete;  // names of NAME.tmp folders
  int done = 0, empty = 0, failed = 0;
  int64_t frames = 0, frames_with_person = 0;
  double wall_s = 0, cpu_s = 0;
};
Status make_report(const std::string& root, Report* r);
// The printed table: counts, frames, frames/s (sum of frames / sum of per-input wall time, i.e.
// the rate of one capture process) and frames per CPU-second, the SLOWEST inputs by wall time,
// and every failed input with its error.
std::string report_table(const Report& r, int slowest = 5);
std::string report_json(const Report& r, int slowest = 5);

}  // namespace batch
}  // namespace mtc
