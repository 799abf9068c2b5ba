// io/frame_source.cpp — FrameSource base, the still-image and folder sources, the factory and
// natural sort. Y4M lives in io/y4m.cpp, MJPEG AVI in io/avi_reader.cpp.
#include "io/frame_source.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>
#include <dirent.h>
#include <sys/stat.h>

#include "io/file.h"
#include "io/image_codec.h"

namespace mtc {
namespace io {

const std::string& FrameSource::frame_label() const {
  char num[24];
  std::snprintf(num, sizeof num, "%lld", (long long)(index_ + 1));
  label_buf_.assign(label_);
  label_buf_.append(": frame ");
  label_buf_.append(num);
  return label_buf_;
}

Status FrameSource::next(ImageU8* out, bool* end) { return advance(out, true, end); }

Status FrameSource::read(bool* end) {
  const bool later = decodes_later();
  read_pending_ = false;
  MTC_TRY(advance(later ? nullptr : &held_, !later, end));
  read_pending_ = !*end;
  return Status::Ok();
}

void FrameSource::decode(ImageU8* out) {
  if (!read_pending_) return;
  read_pending_ = false;
  if (decodes_later()) {
    decode_frame(out);
  } else {
    std::swap(*out, held_);
  }
}

Status FrameSource::advance(ImageU8* out, bool decode, bool* end) {
  *end = false;
  if (failed_) return failure_;
  if (max_frames_ >= 0 && delivered_ >= max_frames_) {
    *end = true;
    return Status::Ok();
  }
  while (index_ + 1 < start_) {  // --start: skip without decoding
    bool e = false;
    Status s = read_frame(out, false, &e);
    if (!s.ok()) {
      failed_ = true;
      failure_ = s;
      return s;
    }
    if (e) {
      *end = true;
      return Status::Ok();
    }
    ++index_;
  }
  Status s = read_frame(out, decode, end);
  if (!s.ok()) {
    failed_ = true;
    failure_ = s;
    return s;
  }
  if (*end) return Status::Ok();
  ++index_;
  ++delivered_;
  return Status::Ok();
}

Status check_frame_size(const std::string& label, long long w, long long h, const FrameSourceOptions& opt) {
  MTC_TRY(check_image_size(label.c_str(), w, h));
  if (opt.max_pixels > 0 && uint64_t(w) * uint64_t(h) > opt.max_pixels)
    return Status::Errorf("%s: frames are %lldx%lld, over the limit of %llu pixels set for this input", label.c_str(), w,
                          h, (unsigned long long)opt.max_pixels);
  return Status::Ok();
}

Status check_header_fps(const std::string& label, const char* what, double fps) {
  if (fps >= kMinFps && fps <= kMaxFps) return Status::Ok();
  return Status::Errorf("%s: %s is %g fps, outside %g..%g (a corrupt header? override with --fps)", label.c_str(), what,
                        fps, kMinFps, kMaxFps);
}

Status finish_open(FrameSource* s, const FrameSourceOptions& opt) {
  if (opt.fps != 0 && !(opt.fps >= kMinFps && opt.fps <= kMaxFps))
    return Status::Errorf("%s: --fps %g is outside %g..%g", s->label_.c_str(), opt.fps, kMinFps, kMaxFps);
  if (opt.start < 0) return Status::Errorf("%s: --start %lld is negative", s->label_.c_str(), (long long)opt.start);
  if (opt.fps > 0) s->fps_ = opt.fps;
  s->label_buf_.reserve(s->label_.size() + 32);
  s->start_ = opt.start;
  s->max_frames_ = opt.max_frames;
  return Status::Ok();
}

namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }
char lower(char c) { return (c >= 'A' && c <= 'Z') ? char(c - 'A' + 'a') : c; }

// ---------------------------------------------------------------------------------- one image
class ImageSource : public FrameSource {
 public:
  const char* kind() const override { return "image"; }
  static Status create(std::vector<uint8_t> bytes, const std::string& label, const FrameSourceOptions& opt,
                       std::unique_ptr<FrameSource>* out) {
    std::unique_ptr<ImageSource> s(new ImageSource);
    s->label_ = label;
    s->bytes_ = std::move(bytes);
    s->dec_.set_max_pixels(opt.max_pixels);
    ImageInfo info;
    MTC_TRY(s->dec_.probe(s->bytes_.data(), s->bytes_.size(), label, &info));
    s->width_ = info.width;
    s->height_ = info.height;
    s->frame_count_ = 1;
    MTC_TRY(finish_open(s.get(), opt));
    *out = std::move(s);
    return Status::Ok();
  }

 protected:
  Status read_frame(ImageU8* out, bool decode, bool* end) override {
    if (done_) {
      *end = true;
      return Status::Ok();
    }
    done_ = true;
    if (!decode) return Status::Ok();
    return dec_.decode(bytes_.data(), bytes_.size(), label_, out);
  }

 private:
  std::vector<uint8_t> bytes_;
  ImageDecoder dec_;
  bool done_ = false;
};

// ------------------------------------------------------------------------------------- folder
class FolderSource : public FrameSource {
 public:
  const char* kind() const override { return "folder"; }
  static Status create(const std::string& dir, const FrameSourceOptions& opt, std::unique_ptr<FrameSource>* out) {
    std::unique_ptr<FolderSource> s(new FolderSource);
    s->label_ = dir;
    MTC_TRY(list_frame_files(dir, &s->files_));
    // The first frame fixes the size; every later frame must match it.
    MTC_TRY(read_file(s->files_[0], kMaxEncodedBytes, &s->buf_));
    s->dec_.set_max_pixels(opt.max_pixels);
    ImageInfo info;
    MTC_TRY(s->dec_.probe(s->buf_.data(), s->buf_.size(), s->files_[0] + " (frame 0 of folder " + dir + ")", &info));
    s->width_ = info.width;
    s->height_ = info.height;
    s->frame_count_ = int64_t(s->files_.size());
    s->dec_.reserve(info.width, info.height, s->buf_.size());
    size_t longest = 0;
    for (const auto& f : s->files_) longest = f.size() > longest ? f.size() : longest;
    s->lab_.reserve(longest + dir.size() + 48);
    MTC_TRY(finish_open(s.get(), opt));
    *out = std::move(s);
    return Status::Ok();
  }

 protected:
  Status read_frame(ImageU8* out, bool decode, bool* end) override {
    const size_t i = size_t(index_ + 1);
    if (i >= files_.size()) {
      *end = true;
      return Status::Ok();
    }
    if (!decode) return Status::Ok();
    // "FILE (frame N of folder DIR)", built in a buffer reserved at open (no allocation).
    char num[24];
    std::snprintf(num, sizeof num, "%zu", i);
    lab_.assign(files_[i]);
    lab_.append(" (frame ");
    lab_.append(num);
    lab_.append(" of folder ");
    lab_.append(label_);
    lab_.append(")");
    const std::string& lab = lab_;
    MTC_TRY(read_into(files_[i], lab));
    ImageInfo info;
    MTC_TRY(dec_.probe(buf_.data(), buf_.size(), lab, &info));
    if (info.width != width_ || info.height != height_)
      return Status::Errorf("%s: is %dx%d, the folder's first frame is %dx%d", lab.c_str(), info.width, info.height,
                            width_, height_);
    return dec_.decode(buf_.data(), buf_.size(), lab, out);
  }

 private:
  // Reads a file into buf_, reusing its capacity (no allocation when frames do not grow).
  Status read_into(const std::string& path, const std::string& lab) {
    errno = 0;
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return Status::Error(io_error_message(lab, "opening", errno));
    struct stat st;
    if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
      std::fclose(f);
      return Status::Error(lab + ": not a regular file");
    }
    if (uint64_t(st.st_size) > kMaxEncodedBytes) {
      std::fclose(f);
      return Status::Errorf("%s: %lld bytes, over the limit of %llu for one frame", lab.c_str(),
                            (long long)st.st_size, (unsigned long long)kMaxEncodedBytes);
    }
    buf_.resize(size_t(st.st_size));
    const size_t got = buf_.empty() ? 0 : std::fread(buf_.data(), 1, buf_.size(), f);
    std::fclose(f);
    if (got != buf_.size()) return Status::Errorf("%s: short read (%zu of %zu bytes)", lab.c_str(), got, buf_.size());
    return Status::Ok();
  }
  std::vector<std::string> files_;
  std::string lab_;
  std::vector<uint8_t> buf_;
  ImageDecoder dec_;
};

bool has_frame_extension(const std::string& name) {
  const size_t dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) return false;
  std::string ext = name.substr(dot + 1);
  for (char& c : ext) c = lower(c);
  return ext == "png" || ext == "jpg" || ext == "jpeg" || ext == "bmp";
}

Status open_stream_by_magic(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt,
                            std::unique_ptr<FrameSource>* out, std::vector<uint8_t>* whole_if_image,
                            bool* is_image) {
  *is_image = false;
  uint8_t head[12] = {0};
  const size_t n = std::fread(head, 1, sizeof head, f);
  if (n == 0) {
    if (own) std::fclose(f);
    return Status::Error(label + ": empty file, no frames");
  }
  const bool y4m = n >= 9 && std::memcmp(head, "YUV4MPEG2", 9) == 0;
  const bool avi = n >= 12 && std::memcmp(head, "RIFF", 4) == 0 && std::memcmp(head + 8, "AVI ", 4) == 0;
  if (y4m || avi) {
    if (std::fseek(f, 0, SEEK_SET) != 0) {
      if (own) std::fclose(f);
      return Status::Error(label + ": cannot rewind");
    }
    return y4m ? open_y4m(f, own, label, opt, out) : open_avi(f, own, label, opt, out);
  }
  if (sniff_image_format(head, n) != ImageFormat::Unknown) {
    *is_image = true;
    (void)whole_if_image;
    if (own) std::fclose(f);
    return Status::Ok();
  }
  if (own) std::fclose(f);
  if (n >= 12 && std::memcmp(head, "RIFF", 4) == 0)
    return Status::Errorf("%s: a RIFF file of type '%.4s', not an AVI", label.c_str(), reinterpret_cast<char*>(head + 8));
  return Status::Error(label +
                       ": not a supported input (expected a JPEG/PNG/BMP image, a Y4M stream, an MJPEG AVI or a "
                       "folder of frames; convert other videos with ffmpeg -f yuv4mpegpipe)");
}

}  // namespace

bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (is_digit(a[i]) && is_digit(b[j])) {
      size_t i0 = i, j0 = j;
      while (i0 < a.size() && a[i0] == '0') ++i0;  // leading zeros do not change the value
      while (j0 < b.size() && b[j0] == '0') ++j0;
      size_t i1 = i0, j1 = j0;
      while (i1 < a.size() && is_digit(a[i1])) ++i1;
      while (j1 < b.size() && is_digit(b[j1])) ++j1;
      const size_t la = i1 - i0, lb = j1 - j0;
      if (la != lb) return la < lb;
      const int c = a.compare(i0, la, b, j0, lb);
      if (c != 0) return c < 0;
      i = i1;
      j = j1;
      continue;
    }
    const char ca = lower(a[i]), cb = lower(b[j]);
    if (ca != cb) return (unsigned char)ca < (unsigned char)cb;
    ++i;
    ++j;
  }
  if ((a.size() - i) != (b.size() - j)) return (a.size() - i) < (b.size() - j);
  return a < b;  // equal under the natural order ("f01" vs "f1", "A" vs "a"): byte order
}

Status list_frame_files(const std::string& dir, std::vector<std::string>* files) {
  files->clear();
  errno = 0;
  DIR* d = opendir(dir.c_str());
  if (!d) return Status::Error(io_error_message(dir, "opening the folder", errno));
  std::vector<std::string> names;
  while (dirent* e = readdir(d)) {
    const std::string name = e->d_name;
    if (name.empty() || name[0] == '.') continue;
    if (!has_frame_extension(name)) continue;
    if (int64_t(names.size()) >= kMaxFrames) {
      closedir(d);
      return Status::Errorf("%s: more than %lld frames in the folder", dir.c_str(), (long long)kMaxFrames);
    }
    names.push_back(name);
  }
  closedir(d);
  if (names.empty()) return Status::Error(dir + ": no frames in the folder (looked for .png .jpg .jpeg .bmp)");
  std::sort(names.begin(), names.end(), natural_less);
  const std::string sep = (!dir.empty() && dir.back() == '/') ? "" : "/";
  files->reserve(names.size());
  for (const auto& n : names) files->push_back(dir + sep + n);
  return Status::Ok();
}

Status open_frame_source(const std::string& path, const FrameSourceOptions& opt, std::unique_ptr<FrameSource>* out) {
  if (path == "-") return open_y4m(stdin, false, "stdin", opt, out);
  struct stat st;
  errno = 0;
  if (stat(path.c_str(), &st) != 0) return Status::Error(io_error_message(path, "opening", errno));
  if (S_ISDIR(st.st_mode)) return FolderSource::create(path, opt, out);
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::Error(io_error_message(path, "opening", errno));
  bool is_image = false;
  MTC_TRY(open_stream_by_magic(f, true, path, opt, out, nullptr, &is_image));
  if (!is_image) return Status::Ok();
  std::vector<uint8_t> bytes;
  MTC_TRY(read_file(path, kMaxEncodedBytes, &bytes));
  return ImageSource::create(std::move(bytes), path, opt, out);
}

Status open_frame_source_memory(const void* data, size_t n, const std::string& label, const FrameSourceOptions& opt,
                                std::unique_ptr<FrameSource>* out) {
  if (n == 0) return Status::Error(label + ": empty input, no frames");
  std::FILE* f = fmemopen(const_cast<void*>(data), n, "rb");
  if (!f) return Status::Error(label + ": cannot open the memory buffer");
  bool is_image = false;
  MTC_TRY(open_stream_by_magic(f, true, label, opt, out, nullptr, &is_image));
  if (!is_image) return Status::Ok();
  const uint8_t* p = static_cast<const uint8_t*>(data);
  return ImageSource::create(std::vector<uint8_t>(p, p + n), label, opt, out);
}

}  // namespace io
}  // namespace mtc
