/* mtc.h — embedding API of libmtc.a (C-compatible; link with a C++ linker: g++ ... build/libmtc.a
 * -pthread).
 *
 *   mtc_config cfg;
 *   mtc_config_init(&cfg);                 // defaults; set width/height (and models_dir)
 *   cfg.width = 640; cfg.height = 480;
 *   char err[256];
 *   mtc_context* ctx = mtc_create(&cfg, err, sizeof err);   // loads nets, plans every buffer
 *   mtc_result res;                                          // caller-owned, fixed size
 *   for (each frame) mtc_process(ctx, rgb, stride_bytes, &res);  // no allocation, no file access
 *   mtc_destroy(ctx);
 *
 * State: everything lives in the context (no global state); contexts are independent, one per
 * thread at a time. mtc_process does not allocate (tests/test_capture.cpp counts).
 * Latency: mtc_process runs stages 1-3 of the frame it is given and returns its result (no added
 * latency); cfg.threads > 1 splits each stage's parallel loops. `mtc capture` goes faster on 2+
 * threads by pipelining (src/capture/pipeline.h: stages 1-2 of frame i+1 beside stage 3 of frame
 * i), which needs the next frame before this one's result: one frame of latency, so it is not
 * what this call does. An embedder who can take that latency can do the same with the C++ API
 * (capture::Capture::front / back on two threads, or capture::run).
 * Smoothing: mtc_process is causal; `mtc capture --smooth L` (a fixed-lag smoother of the fitted
 * motion, L frames of look-ahead, src/capture/smooth.h) is not offered here. C++ embedders can
 * run capture::MotionSmoother on the results.
 * Weights: from cfg.models_dir (.mtcnet files, read in mtc_create only), or, in a build with
 * `make EMBED=1`, from the nets linked into the binary (nn/embedded.h) with no file access.
 *
 * Frames and units
 *   input : RGB8, 3 bytes per pixel, rows STRIDE bytes apart, width x height as configured.
 *   image : pixels, x right, y down, origin at the top-left corner of the top-left pixel.
 *   camera: metres, x right, y down, z forward; fx = fy = focal_px (0: max(width, height)),
 *           cx = width / 2, cy = height / 2.
 *   theta : MTC_JOINTS x 3 axis-angle radians, parent-relative in the model's rest axes
 *           (model: Y up, facing +Z; joint 0 = global rotation; camera = diag(1,-1,-1) * model).
 *   t     : camera-frame position of the pelvis, metres.
 * Joint numbering: mtc_joint_name(j) / mtc_joint_parent(j) (Adam's 62: 22 body + 2 x 20 hand).
 * Parts: mtc_result.confidence and .seen are indexed by mtc_part (body, left hand, right hand,
 *   face, feet).
 * Stage-2 model: the open total-body model models/body.mtcmodel (62 joints, num_shape shape
 *   coefficients φ, num_expr expression coefficients σ; at most MTC_MAX_SHAPE / MTC_MAX_EXPR).
 * Linking: every function is declared MTC_API, which gives it default visibility, so it stays
 *   exported from a shared library built with -fvisibility=hidden; in a static library it is
 *   an ordinary extern function. Windows DLLs: define MTC_SHARED for the build and the users of
 *   the DLL, and MTC_BUILDING while building it.
 */
#ifndef MTC_H
#define MTC_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32) && defined(MTC_SHARED)
#if defined(MTC_BUILDING)
#define MTC_API __declspec(dllexport)
#else
#define MTC_API __declspec(dllimport)
#endif
#elif defined(__GNUC__) || defined(__clang__)
#define MTC_API __attribute__((visibility("default")))
#else
#define MTC_API
#endif

/* The library's release; mtc_version() returns the one it was built as. */
#define MTC_VERSION_MAJOR 0
#define MTC_VERSION_MINOR 1
#define MTC_VERSION_PATCH 0
#define MTC_VERSION "0.1.0"

#define MTC_JOINTS 62
#define MTC_MAX_SHAPE 30   /* capacity of mtc_result.phi (the body model's shape bases at most) */
#define MTC_MAX_EXPR 200   /* capacity of mtc_result.sigma */
#define MTC_API_VERSION 2  /* layout of mtc_config / mtc_result; mtc_create checks it */

/* Index of mtc_result.confidence[] and .seen[]. */
typedef enum mtc_part {
  MTC_PART_BODY = 0,
  MTC_PART_LEFT_HAND = 1,
  MTC_PART_RIGHT_HAND = 2,
  MTC_PART_FACE = 3,
  MTC_PART_FEET = 4,
  MTC_NUM_PARTS = 5
} mtc_part;

typedef struct mtc_context mtc_context;

typedef struct mtc_config {
  int api_version;          /* MTC_API_VERSION */
  int width, height;        /* frame size, pixels (capped as io frames are) */
  const char* models_dir;   /* folder of the .mtcnet files and body.mtcmodel; "embedded:" (the
                               default of an EMBED=1 build) uses the copies linked in: no file is opened */
  const char* body_net;     /* "lite" | "full" | "heavy" */
  double focal_px;          /* 0: max(width, height) */
  int threads;              /* worker threads, >= 1; results do not depend on it */
  int upper_body;           /* 1: head-and-shoulders footage (paper Section 4.5) */
  int hands, face;          /* 1: run those nets */
  int video;                /* 1: consecutive frames (tracking, warm starts); 0: independent stills */
  int track;                /* 1: stage-3 texture tracking (paper Sec. 3.4) when video is 1 */
} mtc_config;

typedef struct mtc_result {
  int frame;                             /* the index passed to mtc_process */
  int person;                            /* 1 when a person was found and fitted */
  float theta[MTC_JOINTS][3];            /* θ */
  int num_shape;
  float phi[MTC_MAX_SHAPE];              /* φ, shared over the sequence */
  int num_expr;
  float sigma[MTC_MAX_EXPR];             /* σ */
  float t[3];                            /* camera frame, metres */
  float joints3d[MTC_JOINTS][3];         /* camera frame, metres */
  float joints2d[MTC_JOINTS][2];         /* image px */
  float confidence[MTC_NUM_PARTS];       /* per mtc_part, in [0, 1] */
  int seen[MTC_NUM_PARTS];               /* per mtc_part; 0 for parts not measured this frame */
  int tracked;                           /* 1: stage 3 refined this frame's theta and t */
  double ms_stage1, ms_stage2, ms_stage3;  /* wall-clock time of this call's stages */
} mtc_result;

/* Fills CFG with the defaults (models_dir "models", or "embedded:" in an EMBED=1 build, body_net "full", threads 1, hands, face, video, track). */
MTC_API void mtc_config_init(mtc_config* cfg);
/* NULL on failure, with a message naming the file/net/value in ERR (ERR_SIZE bytes, may be 0); out
 * of memory or a worker thread that cannot be started is such a failure (no exception escapes). */
MTC_API mtc_context* mtc_create(const mtc_config* cfg, char* err, size_t err_size);
/* One frame. Returns 0 on success (res->person says whether anybody was found), -1 on error
 * (mtc_last_error), out of memory included: no exception escapes. Allocation-free. */
MTC_API int mtc_process(mtc_context* ctx, const uint8_t* rgb, size_t stride_bytes, int frame_index, mtc_result* res);
/* Forget tracking state and the shared shape (a new clip). */
MTC_API void mtc_reset(mtc_context* ctx);
MTC_API const char* mtc_last_error(const mtc_context* ctx);
MTC_API void mtc_destroy(mtc_context* ctx);
MTC_API const char* mtc_joint_name(int j);  /* "pelvis", ..., "r_pinky4"; "" out of range */
MTC_API int mtc_joint_parent(int j);        /* -1 for the pelvis and out of range */
MTC_API const char* mtc_version(void);      /* MTC_VERSION of the library linked in */

/* ---- Several people per frame (src/capture/people.h, docs/people.md) ----
 *   mtc_context* ctx = mtc_create_people(&cfg, 4, err, sizeof err);   // up to 4 people
 *   mtc_person people[MTC_MAX_PEOPLE];                                // caller-owned, fixed size
 *   int n;
 *   for (each frame) mtc_process_people(ctx, rgb, stride, i, people, MTC_MAX_PEOPLE, &n);
 * people[0..n) are the persons fitted in this frame, ascending person_id; an id stays with its
 * person across frames (a person hidden for up to 2 s keeps it) and is never reused. No
 * allocation per frame, with one exception: in video (cfg.video 1) the multi-person detector
 * (MoveNet MultiPose, about 14 MiB of weights and activations) is loaded the first time a
 * detection shows that the scene may hold someone besides the person followed, as `mtc capture`
 * does; that call allocates it once, and a clip that only ever shows one person never does. The
 * results are the same as with the detector loaded in mtc_create_people. With cfg.video 0 it is
 * loaded in mtc_create_people and no call allocates. mtc_process is refused on such a context,
 * and mtc_process_people on one from mtc_create. */
#define MTC_MAX_PEOPLE 8

typedef struct mtc_person {
  int person_id;      /* >= 0, never reused within the context's life */
  float box[4];       /* the person's visible body landmarks: xmin, ymin, xmax, ymax (image px) */
  mtc_result result;  /* as mtc_process's (person = 1) */
} mtc_person;

/* As mtc_create, following up to MAX_PEOPLE (1..MTC_MAX_PEOPLE) people per frame; the nets'
 * weights are loaded once and shared, every person's buffers are planned here (in video, the
 * multi-person detector's weights wait for the first scene that needs them; see above). */
mtc_context* mtc_create_people(const mtc_config* cfg, int max_people, char* err, size_t err_size);
/* One frame: at most CAPACITY people into PEOPLE (caller-owned), *N how many. 0 on success, -1
 * on error (mtc_last_error). Allocation-free but for the one load of the multi-person detector
 * in video (above); out of memory there is a -1 naming it. */
int mtc_process_people(mtc_context* ctx, const uint8_t* rgb, size_t stride_bytes, int frame_index, mtc_person* people,
                       int capacity, int* n);

#ifdef __cplusplus
}
#endif
#endif /* MTC_H */
