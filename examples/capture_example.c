/* examples/capture_example.c — the smallest program embedding libmtc (include/mtc.h), in C.
 *
 *   make build/examples/capture_example
 *   build/examples/capture_example MODELS_DIR FRAME.ppm [FRAMES]
 *
 * Reads one binary PPM (P6, RGB8; `ffmpeg -i photo.jpg photo.ppm` makes one), feeds it FRAMES
 * times (default 1) as a video, and prints whether a person was found, the root translation
 * and the pelvis/wrist joints of the last frame. Exit 0 when a person was found in every frame,
 * 3 when nobody was, 1 on an error. Everything below is plain C99 + mtc.h.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mtc.h"

static unsigned char* read_ppm(const char* path, int* w, int* h) {
  FILE* f = fopen(path, "rb");
  if (!f) {
    fprintf(stderr, "%s: cannot open\n", path);
    return NULL;
  }
  int maxv = 0;
  if (fscanf(f, "P6 %d %d %d", w, h, &maxv) != 3 || maxv != 255 || *w <= 0 || *h <= 0 || *w > 8192 || *h > 8192) {
    fprintf(stderr, "%s: not a binary 8-bit PPM (P6)\n", path);
    fclose(f);
    return NULL;
  }
  fgetc(f); /* the single whitespace after maxval */
  size_t n = (size_t)*w * (size_t)*h * 3;
  unsigned char* px = (unsigned char*)malloc(n);
  if (!px || fread(px, 1, n, f) != n) {
    fprintf(stderr, "%s: truncated pixel data\n", path);
    free(px);
    fclose(f);
    return NULL;
  }
  fclose(f);
  return px;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s MODELS_DIR FRAME.ppm [FRAMES]\n", argv[0]);
    return 2;
  }
  int w = 0, h = 0, frames = argc > 3 ? atoi(argv[3]) : 1;
  unsigned char* rgb = read_ppm(argv[2], &w, &h);
  if (!rgb) return 1;
  mtc_config cfg;
  mtc_config_init(&cfg);
  cfg.width = w;
  cfg.height = h;
  cfg.models_dir = argv[1];
  char err[512];
  mtc_context* ctx = mtc_create(&cfg, err, sizeof err);
  if (!ctx) {
    fprintf(stderr, "mtc_create: %s\n", err);
    free(rgb);
    return 1;
  }
  static mtc_result res; /* ~4 KB, fixed size */
  int found = 0;
  for (int i = 0; i < frames; ++i) {
    if (mtc_process(ctx, rgb, (size_t)w * 3, i, &res) != 0) {
      fprintf(stderr, "mtc_process: %s\n", mtc_last_error(ctx));
      mtc_destroy(ctx);
      free(rgb);
      return 1;
    }
    found += res.person;
  }
  printf("frames %d person %d\n", frames, found);
  if (res.person) {
    printf("t %.4f %.4f %.4f\n", res.t[0], res.t[1], res.t[2]);
    const int show[3] = {0, 20, 21};
    for (int k = 0; k < 3; ++k) {
      const int j = show[k];
      printf("joint %s 3d %.4f %.4f %.4f 2d %.1f %.1f\n", mtc_joint_name(j), res.joints3d[j][0], res.joints3d[j][1],
             res.joints3d[j][2], res.joints2d[j][0], res.joints2d[j][1]);
    }
    printf("stage1 %.1f ms stage2 %.1f ms stage3 %.1f ms tracked %d\n", res.ms_stage1, res.ms_stage2, res.ms_stage3, res.tracked);
  }
  mtc_destroy(ctx);
  free(rgb);
  return found == frames ? 0 : 3;
}
