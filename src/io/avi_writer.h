// io/avi_writer.h — MJPEG AVI writer (AVI 1.0 RIFF, one video stream, an idx1 index), so the
// overlay video plays in any player (ffmpeg/VLC/mpv read it; a test checks ffprobe's count).
//
// Layout written (fields as in io/avi_reader.cpp's FORMAT comment):
//   RIFF 'AVI ' { LIST 'hdrl' { avih, LIST 'strl' { strh 'vids' 'MJPG', strf BITMAPINFOHEADER
//   MJPG 24 bit } }, LIST 'movi' { '00dc' JPEG ... }, idx1 { '00dc' AVIIF_KEYFRAME offset size } }
// Frame rate: rate/scale = round(fps * 1000) / 1000. Sizes and frame counts in the headers are
// patched by close(); a run killed before close() leaves a file whose movi size is 0, which
// players (and io's reader) read to the end of the file.
// Limits: AVI 1.0 RIFF sizes are 32-bit; add() refuses a frame that would take the file past
// kMaxAviBytes (1 GiB) with a clear message. Every frame must have the size given to open().
// Heap: open() reserves the JPEG buffer and the index for EXPECTED_FRAMES; add() then does not
// allocate while frames stay within that.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/status.h"
#include "io/file.h"

namespace mtc {
namespace io {

constexpr uint64_t kMaxAviBytes = 1ull << 30;

class AviWriter {
 public:
  Status open(const std::string& path, int width, int height, double fps, int quality = 90,
              int64_t expected_frames = 0);
  // Encodes RGB8 (3 channels) FRAME as JPEG and appends it.
  Status add(const ImageU8& frame);
  // Appends an already encoded JPEG frame.
  Status add_jpeg(const uint8_t* jpeg, size_t n);
  // Writes idx1, patches the headers, closes. Errors (disk full) are reported.
  Status close();
  int64_t frames() const { return frames_; }

 private:
  OutFile f_;
  std::string path_;
  int width_ = 0, height_ = 0, quality_ = 90;
  int64_t frames_ = 0;
  uint64_t movi_pos_ = 0;  // file offset of the 'movi' fourcc
  uint32_t max_frame_ = 0;
  std::vector<uint8_t> jpeg_;
  std::vector<uint32_t> index_;  // offset, size per frame
  bool open_ = false;
};

}  // namespace io
}  // namespace mtc
