// io/frame_source.h — where frames come from: one still image, a folder of frames, a Y4M stream
// (file or stdin), an MJPEG AVI. All deliver RGB8 frames (core/image.h frame: pixels, x right,
// y down, origin at the top-left pixel's corner) of one size fixed when the source opens.
//
//   std::unique_ptr<io::FrameSource> src;
//   MTC_TRY(io::open_frame_source(path, opts, &src));   // "-" = Y4M on stdin
//   frame.reserve(src->width(), src->height(), 3);      // start-up; next() then does not allocate
//   (image, Y4M and AVI sources: none after the first frame, tested; a folder source opens one
//   file per frame, and libc's fopen allocates its FILE)
//   for (bool end = false;;) { MTC_TRY(src->next(&frame, &end)); if (end) break; ... }
//
// What the path means: "-" is a Y4M stream on stdin; a directory is a folder of .png/.jpg/.jpeg
// /.bmp frames in natural order (frame2 before frame10); a file is recognised by its content
// (YUV4MPEG2 magic, RIFF/AVI, JPEG/PNG/BMP magic), not its name.
//
// Errors name the file and the frame (0-based index, as in params.jsonl): "clip.avi: frame 41:
// truncated, the file ends after 120 of the frame's 9000 bytes". A stream that ends mid-frame
// delivers every whole frame before it,
// then returns that error; a stream that ends on a frame boundary returns end = true.
//
// Limits (README "Limits"): frame size capped by core/image.h check_image_size (checked from
// the header before any buffer is sized), at most kMaxFrames frames, one encoded frame at most
// kMaxEncodedBytes (io/image_codec.h). Header fields that exceed a cap are refused at open().
//
// Time: frame i is at time (i / fps) seconds. fps comes from the container (Y4M F, AVI strh
// rate/scale); FrameSourceOptions::fps overrides it and is the only source for stills and
// folders (0 there means unknown: fps() returns 0 and fps_known() false).
#pragma once
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/status.h"

namespace mtc {
namespace io {

constexpr int64_t kMaxFrames = int64_t(1) << 24;  // 16.7 M frames (6.5 days at 30 fps)
// Frame rates mtc accepts, from --fps or from a header (Y4M F, AVI strh rate/scale or avih):
// a header outside this range is refused at open, before any frame, unless --fps overrides it.
constexpr double kMinFps = 0.001, kMaxFps = 1e4;
// "LABEL: WHAT is F fps, outside 0.001..10000 (override with --fps)" when F is out of range.
Status check_header_fps(const std::string& label, const char* what, double fps);

struct FrameSourceOptions {
  double fps = 0;            // > 0: overrides / supplies the frame rate
  int64_t start = 0;         // first frame delivered (earlier frames are skipped, not decoded)
  int64_t max_frames = -1;   // stop after this many frames (-1: all)
  uint64_t max_pixels = 0;   // > 0: a tighter frame-size cap than core/image.h's (embedders, fuzzing)
};

// check_image_size plus OPT.max_pixels; called on header sizes before any frame buffer exists.
Status check_frame_size(const std::string& label, long long w, long long h, const FrameSourceOptions& opt);

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Delivers the next frame into *out (reset to width x height x 3) and sets *end = false; at a
  // clean end of stream sets *end = true and returns Ok. After an error the source stays failed.
  Status next(ImageU8* out, bool* end);
  // next() in two steps, for a loop that reads a frame before a buffer is free to hold it
  // (capture/pipeline.cpp): read() takes the next frame (end and errors as next()) and keeps it
  // in the source; decode() writes it into *out (reset to width x height x 3; nothing when no
  // frame is pending). A Y4M stream keeps the frame's planes (1.5 B/px for 4:2:0) until decode();
  // the other sources decode in read() into an RGB frame of their own that decode() swaps with
  // *out. The bytes are those of next().
  Status read(bool* end);
  void decode(ImageU8* out);

  int width() const { return width_; }
  int height() const { return height_; }
  double fps() const { return fps_; }
  bool fps_known() const { return fps_ > 0; }
  // Index (in the whole stream, counting skipped frames) of the frame last delivered; -1 before.
  int64_t frame_index() const { return index_; }
  // Frames in the stream as its header says (-1: unknown, e.g. Y4M or stdin).
  int64_t frame_count() const { return frame_count_; }
  const std::string& label() const { return label_; }
  virtual const char* kind() const = 0;  // "image", "folder", "y4m", "avi"

 protected:
  // Reads frame number index_+1 into *out (decode == false: skip it cheaply). *end at a clean end.
  virtual Status read_frame(ImageU8* out, bool decode, bool* end) = 0;
  // true: read_frame(out, false, end) keeps the frame's bytes and decode_frame(out) converts
  // them (cannot fail); read() then skips the RGB frame of its own.
  virtual bool decodes_later() const { return false; }
  virtual void decode_frame(ImageU8* /*out*/) {}
  // "LABEL: frame N" (N = 0-based index of the frame being read, as in params.jsonl); built in a buffer
  // reserved at open, so naming the frame on every decode does not allocate.
  const std::string& frame_label() const;

  std::string label_;
  int width_ = 0, height_ = 0;
  double fps_ = 0;
  int64_t frame_count_ = -1;
  int64_t index_ = -1;
  int64_t start_ = 0, max_frames_ = -1, delivered_ = 0;
  bool failed_ = false;
  Status failure_;
  mutable std::string label_buf_;
  ImageU8 held_;               // read()'s frame for sources that do not decode later
  bool read_pending_ = false;  // read() took a frame that decode() has not written yet
  Status advance(ImageU8* out, bool decode, bool* end);  // next() with read_frame's DECODE
  friend Status finish_open(FrameSource*, const FrameSourceOptions&);
};

Status open_frame_source(const std::string& path, const FrameSourceOptions& opt, std::unique_ptr<FrameSource>* out);
// Opens an in-memory file (fuzzing, embedded inputs); LABEL names it in messages. The bytes must
// outlive the source.
Status open_frame_source_memory(const void* data, size_t n, const std::string& label, const FrameSourceOptions& opt,
                                std::unique_ptr<FrameSource>* out);

// Readers over an open stdio stream (taken over: closed by the source when OWN is true).
Status open_y4m(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt,
                std::unique_ptr<FrameSource>* out);
Status open_avi(std::FILE* f, bool own, const std::string& label, const FrameSourceOptions& opt,
                std::unique_ptr<FrameSource>* out);

// Natural order of file names: runs of digits compare by value ("frame2" < "frame10"),
// other characters by byte, case-insensitively; ties broken by plain byte order so the order
// is total and deterministic.
bool natural_less(const std::string& a, const std::string& b);

// Lists the frames of folder DIR (extensions .png .jpg .jpeg .bmp, case-insensitive), natural
// order, full paths. Empty folder / no frames -> error naming the folder.
Status list_frame_files(const std::string& dir, std::vector<std::string>* files);

}  // namespace io
}  // namespace mtc
