// batch/batch.cpp — see batch.h.
#include "batch/batch.h"

#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include "core/json.h"
#include "io/text.h"

namespace mtc {
namespace batch {

uint64_t fnv1a64(const std::string& s) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

namespace {

std::string hex(uint64_t v, int digits) {
  static const char* d = "0123456789abcdef";
  std::string s(size_t(digits), '0');
  for (int i = digits - 1; i >= 0; --i, v >>= 4) s[size_t(i)] = d[v & 15];
  return s;
}

std::string slurp(const std::string& path, bool* ok) {
  std::ifstream f(path, std::ios::binary);
  *ok = bool(f);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace

std::string absolute_path(const std::string& path, const std::string& cwd) {
  const std::string full = !path.empty() && path[0] == '/' ? path : cwd + "/" + path;
  std::vector<std::string> parts;
  size_t a = 0;
  while (a <= full.size()) {
    size_t b = full.find('/', a);
    if (b == std::string::npos) b = full.size();
    const std::string p = full.substr(a, b - a);
    if (p == "..") {
      if (!parts.empty()) parts.pop_back();
    } else if (!p.empty() && p != ".") {
      parts.push_back(p);
    }
    a = b + 1;
  }
  std::string out;
  for (const std::string& p : parts) out += "/" + p;
  return out.empty() ? "/" : out;
}

std::string stable_name(const std::string& abs_path) {
  std::string base = abs_path.substr(abs_path.rfind('/') + 1);
  const size_t dot = base.rfind('.');
  if (dot != std::string::npos && dot > 0) base.resize(dot);
  std::string s;
  for (unsigned char c : base) {
    const bool keep = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                      c == '_' || c == '-';
    s.push_back(keep ? char(c) : '_');
    if (s.size() == 40) break;
  }
  if (s.empty()) s = "input";
  if (s[0] == '.') s[0] = '_';
  return s + "-" + hex(fnv1a64(abs_path) >> 32, 8);  // the high half: the low bits of FNV mix poorly
}

Status split_words(const std::string& line, std::vector<std::string>* words) {
  words->clear();
  std::string w;
  bool in_word = false;
  char quote = 0;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quote) {
      if (c == quote) {
        quote = 0;
      } else if (c == '\\' && quote == '"' && i + 1 < line.size() && (line[i + 1] == '"' || line[i + 1] == '\\')) {
        w.push_back(line[++i]);
      } else {
        w.push_back(c);
      }
    } else if (c == ' ' || c == '\t' || c == '\r') {
      if (in_word) words->push_back(w);
      w.clear();
      in_word = false;
    } else if (c == '\'' || c == '"') {
      quote = c;
      in_word = true;
    } else if (c == '\\') {
      if (i + 1 >= line.size()) return Status::Error("a backslash ends the line");
      w.push_back(line[++i]);
      in_word = true;
    } else {
      w.push_back(c);
      in_word = true;
    }
  }
  if (quote) return Status::Errorf("unterminated %c quote", quote);
  if (in_word) words->push_back(w);
  return Status::Ok();
}

Status parse_list(const std::string& text, const std::string& label, const std::string& cwd, std::vector<Item>* items) {
  items->clear();
  std::unordered_map<std::string, size_t> by_path, by_name;
  size_t a = 0;
  int line_no = 0;
  while (a < text.size()) {
    size_t b = text.find('\n', a);
    if (b == std::string::npos) b = text.size();
    const std::string line = text.substr(a, b - a);
    a = b + 1;
    ++line_no;
    const std::string where = label + ":" + std::to_string(line_no) + ": ";
    if (line.find('\0') != std::string::npos) return Status::Error(where + "a NUL byte (is this a text file?)");
    std::vector<std::string> words;
    Status st = split_words(line, &words);
    if (!st.ok()) return Status::Error(where + st.message());
    if (words.empty() || words[0][0] == '#') continue;
    Item it;
    it.line = line_no;
    if (words[0][0] == '-' && words[0] != "-")
      return Status::Error(where + "'" + words[0] + "': the input comes first, then its options");
    if (words[0] == "-") return Status::Error(where + "input '-' (stdin) cannot be batched; give a file");
    it.input = words[0];
    for (size_t i = 1; i < words.size(); ++i) {
      const std::string& w = words[i];
      if (w == "-o" || w == "--threads" || w == "--quiet")
        return Status::Error(where + w + " is set by mtc batch (-o ROOT, --threads N), not per input");
      it.options.push_back(w);
    }
    it.abs_path = absolute_path(it.input, cwd);
    it.name = stable_name(it.abs_path);
    auto p = by_path.find(it.abs_path);
    if (p != by_path.end())
      return Status::Error(where + "duplicate input " + it.input + " (the same file as line " +
                           std::to_string((*items)[p->second].line) + ", " + it.abs_path + ")");
    auto n = by_name.find(it.name);
    if (n != by_name.end())
      return Status::Error(where + "name collision: " + it.abs_path + " and " + (*items)[n->second].abs_path +
                           " (line " + std::to_string((*items)[n->second].line) + ") both map to output folder " +
                           it.name + "; rename or move one of them");
    by_path[it.abs_path] = items->size();
    by_name[it.name] = items->size();
    items->push_back(std::move(it));
  }
  return Status::Ok();
}

std::string options_hash(const std::vector<std::string>& global, const std::vector<std::string>& line) {
  std::string s;
  for (const std::string& w : global) s += w + '\0';
  s += '\1';
  for (const std::string& w : line) s += w + '\0';
  return hex(fnv1a64(s), 16);
}

std::string status_json(const InputStatus& s) {
  std::string o = "{\n  \"schema\": ";
  io::append_json_string(&o, kStatusSchema);
  auto str = [&](const char* k, const std::string& v, bool null_if_empty) {
    o += ",\n  \"";
    o += k;
    o += "\": ";
    if (null_if_empty && v.empty())
      o += "null";
    else
      io::append_json_string(&o, v);
  };
  auto num = [&](const char* k, double v) {
    o += ",\n  \"";
    o += k;
    o += "\": ";
    io::append_json_double(&o, v);
  };
  auto integer = [&](const char* k, long long v) {
    o += ",\n  \"";
    o += k;
    o += "\": ";
    io::append_int(&o, v);
  };
  str("input", s.input, false);
  str("name", s.name, false);
  o += ",\n  \"options\": [";
  for (size_t i = 0; i < s.options.size(); ++i) {
    if (i) o += ", ";
    io::append_json_string(&o, s.options[i]);
  }
  o += "]";
  str("options_hash", s.options_hash, false);
  str("state", s.state, false);
  integer("frames", s.frames);
  integer("frames_with_person", s.frames_with_person);
  num("wall_s", s.wall_s);
  num("fps", s.wall_s > 0 ? double(s.frames) / s.wall_s : 0.0);
  num("cpu_s", s.cpu_s);
  num("max_rss_mb", s.max_rss_mb);
  integer("threads", s.threads);
  integer("exit_code", s.exit_code);
  str("error", s.error, true);
  str("mtc_version", s.mtc_version, false);
  o += "\n}\n";
  return o;
}

Status read_status(const std::string& path, InputStatus* s) {
  *s = InputStatus();
  Json j;
  JsonLimits lim;
  lim.max_bytes = 1u << 20;
  MTC_TRY(Json::parse_file(path, &j, lim));
  if (!j.is_object()) return Status::Error(path + ": not a JSON object");
  const Json* schema = j.find("schema");
  if (!schema || !schema->is_string() || schema->as_string() != kStatusSchema)
    return Status::Error(path + ": \"schema\" is not \"" + std::string(kStatusSchema) + "\"");
  auto get_str = [&](const char* k, std::string* v, bool nullable) -> Status {
    const Json* x = j.find(k);
    if (x && nullable && x->is_null()) return Status::Ok();
    if (!x || !x->is_string()) return Status::Error(path + ": \"" + k + "\" missing or not a string");
    *v = x->as_string();
    return Status::Ok();
  };
  auto get_num = [&](const char* k, double* v) -> Status {
    const Json* x = j.find(k);
    if (!x || !x->is_number()) return Status::Error(path + ": \"" + k + "\" missing or not a number");
    *v = x->as_double();
    return Status::Ok();
  };
  auto get_int = [&](const char* k, int64_t* v) -> Status {
    const Json* x = j.find(k);
    if (!x || !x->is_number() || !x->as_int64(v)) return Status::Error(path + ": \"" + k + "\" missing or not an integer");
    return Status::Ok();
  };
  MTC_TRY(get_str("input", &s->input, false));
  MTC_TRY(get_str("name", &s->name, false));
  MTC_TRY(get_str("options_hash", &s->options_hash, false));
  MTC_TRY(get_str("state", &s->state, false));
  MTC_TRY(get_str("error", &s->error, true));
  MTC_TRY(get_str("mtc_version", &s->mtc_version, false));
  if (s->state != "done" && s->state != "empty" && s->state != "failed")
    return Status::Error(path + ": unknown state \"" + s->state + "\"");
  const Json* opts = j.find("options");
  if (!opts || !opts->is_array()) return Status::Error(path + ": \"options\" missing or not an array");
  for (const Json& o : opts->items()) {
    if (!o.is_string()) return Status::Error(path + ": \"options\" holds a non-string");
    s->options.push_back(o.as_string());
  }
  int64_t t = 0, e = 0;
  MTC_TRY(get_int("frames", &s->frames));
  MTC_TRY(get_int("frames_with_person", &s->frames_with_person));
  MTC_TRY(get_num("wall_s", &s->wall_s));
  MTC_TRY(get_num("cpu_s", &s->cpu_s));
  MTC_TRY(get_num("max_rss_mb", &s->max_rss_mb));
  MTC_TRY(get_int("threads", &t));
  MTC_TRY(get_int("exit_code", &e));
  s->threads = int(t);
  s->exit_code = int(e);
  return Status::Ok();
}

Status count_frames(const std::string& params_path, int64_t* frames, int64_t* with_person) {
  *frames = *with_person = 0;
  bool ok = false;
  const std::string text = slurp(params_path, &ok);
  if (!ok) return Status::Ok();
  size_t a = 0;
  int64_t line = 0;
  while (a < text.size()) {
    const size_t b = text.find('\n', a);
    if (b == std::string::npos) break;  // unterminated: the writer was killed mid-line
    ++line;
    Json j;
    MTC_TRY(Json::parse(text.substr(a, b - a), params_path + ":" + std::to_string(line), &j));
    a = b + 1;
    // several people (schema 0.2, `--max-people` 2+): one line per fitted person, counted by the
    // frame's closing {"frame":F,"people":[ids]} line: a frame, with a person when ids is not empty
    if (const Json* ids = j.find("people")) {
      if (!ids->is_array()) return Status::Error(params_path + ":" + std::to_string(line) + ": \"people\" is not a list");
      ++*frames;
      if (ids->size() > 0) ++*with_person;
      continue;
    }
    if (j.find("person_id")) continue;
    const Json* p = j.find("person");
    if (!p || !p->is_bool()) return Status::Error(params_path + ":" + std::to_string(line) + ": no \"person\" flag");
    ++*frames;
    if (p->as_bool()) ++*with_person;
  }
  return Status::Ok();
}

std::string capture_error(const std::string& log) {
  std::string out;
  size_t a = 0;
  while (a < log.size()) {
    size_t b = log.find('\n', a);
    if (b == std::string::npos) b = log.size();
    std::string line = log.substr(a, b - a);
    a = b + 1;
    const size_t cr = line.rfind('\r');  // the progress line ends with \r-separated updates
    if (cr != std::string::npos) line = line.substr(cr + 1);
    const std::string pre = "mtc capture: ";
    if (line.compare(0, pre.size(), pre) != 0) continue;
    const std::string msg = line.substr(pre.size());
    long long n = 0;
    char rest[16] = {0};
    if (std::sscanf(msg.c_str(), "%lld frames%15s", &n, rest) == 2 && std::string(rest) == ",") continue;  // summary
    if (msg.compare(0, 5, "note:") == 0 || msg.compare(0, 8, "warning:") == 0) continue;
    if (!out.empty()) out += "; ";
    out += msg;
  }
  return out;
}

Status make_report(const std::string& root, Report* r) {
  *r = Report();
  r->root = root;
  DIR* d = opendir(root.c_str());
  if (!d) return Status::Error(root + ": cannot open the batch folder");
  std::vector<std::string> names;
  while (dirent* e = readdir(d)) {
    const std::string n = e->d_name;
    if (n.empty() || n[0] == '.') continue;
    names.push_back(n);
  }
  closedir(d);
  std::sort(names.begin(), names.end());
  for (const std::string& n : names) {
    const std::string dir = root + "/" + n;
    struct stat sb;
    if (::stat(dir.c_str(), &sb) != 0 || !S_ISDIR(sb.st_mode)) continue;
    if (n.size() > 4 && n.compare(n.size() - 4, 4, ".tmp") == 0) {
      r->incomplete.push_back(n.substr(0, n.size() - 4));
      continue;
    }
    InputStatus s;
    const Status st = read_status(dir + "/status.json", &s);
    if (!st.ok()) {
      r->unreadable.push_back(n + ": " + st.message());
      continue;
    }
    if (s.state == "done") ++r->done;
    if (s.state == "empty") ++r->empty;
    if (s.state == "failed") ++r->failed;
    r->frames += s.frames;
    r->frames_with_person += s.frames_with_person;
    r->wall_s += s.wall_s;
    r->cpu_s += s.cpu_s;
    r->inputs.push_back(std::move(s));
  }
  return Status::Ok();
}

namespace {

std::vector<const InputStatus*> slowest_of(const Report& r, int k) {
  std::vector<const InputStatus*> v;
  for (const InputStatus& s : r.inputs) v.push_back(&s);
  std::stable_sort(v.begin(), v.end(), [](const InputStatus* a, const InputStatus* b) { return a->wall_s > b->wall_s; });
  if (int(v.size()) > k) v.resize(size_t(k));
  return v;
}

}  // namespace

std::string report_table(const Report& r, int slowest) {
  std::string o;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "mtc batch report: %s\n"
                "  inputs %zu: done %d, empty %d, failed %d; incomplete (NAME.tmp) %zu; unreadable status %zu\n"
                "  frames %lld (%lld with a person); capture wall %.1f s, %.2f frames/s per capture process; "
                "cpu %.1f s, %.2f frames per cpu-second\n",
                r.root.c_str(), r.inputs.size(), r.done, r.empty, r.failed, r.incomplete.size(), r.unreadable.size(),
                (long long)r.frames, (long long)r.frames_with_person, r.wall_s, r.wall_s > 0 ? r.frames / r.wall_s : 0.0,
                r.cpu_s, r.cpu_s > 0 ? r.frames / r.cpu_s : 0.0);
  o += buf;
  const std::vector<const InputStatus*> slow = slowest_of(r, slowest);
  if (!slow.empty()) {
    std::snprintf(buf, sizeof buf, "slowest inputs:\n  %9s %8s %8s %8s  %-7s %s\n", "wall s", "frames", "fps", "RSS MB",
                  "state", "name (input)");
    o += buf;
    for (const InputStatus* s : slow) {
      std::snprintf(buf, sizeof buf, "  %9.2f %8lld %8.2f %8.1f  %-7s ", s->wall_s, (long long)s->frames,
                    s->wall_s > 0 ? s->frames / s->wall_s : 0.0, s->max_rss_mb, s->state.c_str());
      o += buf + s->name + " (" + s->input + ")\n";
    }
  }
  if (r.failed > 0) {
    o += "failed inputs:\n";
    for (const InputStatus& s : r.inputs)
      if (s.state == "failed") o += "  " + s.name + " (" + s.input + "): " + s.error + "\n";
  }
  if (!r.incomplete.empty()) {
    o += "incomplete (running, or abandoned and redone by the next run):\n";
    for (const std::string& n : r.incomplete) o += "  " + n + "\n";
  }
  if (!r.unreadable.empty()) {
    o += "unreadable status.json:\n";
    for (const std::string& n : r.unreadable) o += "  " + n + "\n";
  }
  return o;
}

std::string report_json(const Report& r, int slowest) {
  std::string o = "{\n  \"schema\": ";
  io::append_json_string(&o, kReportSchema);
  o += ",\n  \"root\": ";
  io::append_json_string(&o, r.root);
  o += ",\n  \"inputs\": " + std::to_string(r.inputs.size());
  o += ",\n  \"done\": " + std::to_string(r.done);
  o += ",\n  \"empty\": " + std::to_string(r.empty);
  o += ",\n  \"failed\": " + std::to_string(r.failed);
  o += ",\n  \"frames\": " + std::to_string(r.frames);
  o += ",\n  \"frames_with_person\": " + std::to_string(r.frames_with_person);
  o += ",\n  \"wall_s\": ";
  io::append_json_double(&o, r.wall_s);
  o += ",\n  \"frames_per_s\": ";
  io::append_json_double(&o, r.wall_s > 0 ? r.frames / r.wall_s : 0.0);
  o += ",\n  \"cpu_s\": ";
  io::append_json_double(&o, r.cpu_s);
  o += ",\n  \"frames_per_cpu_s\": ";
  io::append_json_double(&o, r.cpu_s > 0 ? r.frames / r.cpu_s : 0.0);
  auto strings = [&](const char* key, const std::vector<std::string>& v) {
    o += ",\n  \"";
    o += key;
    o += "\": [";
    for (size_t i = 0; i < v.size(); ++i) {
      if (i) o += ", ";
      io::append_json_string(&o, v[i]);
    }
    o += "]";
  };
  strings("incomplete", r.incomplete);
  strings("unreadable", r.unreadable);
  auto entry = [&](const InputStatus& s) {
    o += "{\"name\": ";
    io::append_json_string(&o, s.name);
    o += ", \"input\": ";
    io::append_json_string(&o, s.input);
    o += ", \"state\": ";
    io::append_json_string(&o, s.state);
    o += ", \"frames\": " + std::to_string(s.frames) + ", \"wall_s\": ";
    io::append_json_double(&o, s.wall_s);
    o += ", \"error\": ";
    if (s.error.empty())
      o += "null";
    else
      io::append_json_string(&o, s.error);
    o += "}";
  };
  o += ",\n  \"slowest\": [";
  const std::vector<const InputStatus*> slow = slowest_of(r, slowest);
  for (size_t i = 0; i < slow.size(); ++i) {
    o += i ? ",\n    " : "\n    ";
    entry(*slow[i]);
  }
  o += slow.empty() ? "]" : "\n  ]";
  o += ",\n  \"failed_inputs\": [";
  bool first = true;
  for (const InputStatus& s : r.inputs) {
    if (s.state != "failed") continue;
    o += first ? "\n    " : ",\n    ";
    first = false;
    entry(s);
  }
  o += first ? "]" : "\n  ]";
  o += "\n}\n";
  return o;
}

}  // namespace batch
}  // namespace mtc
