// capi/mtc_capi.cpp — include/mtc.h over capture::Capture (frames and units: see mtc.h).
// A context owns its thread pool, its frame buffer and the whole pipeline; nothing is global.
// No C++ exception crosses the C boundary: an allocation failure (std::bad_alloc) or a thread that
// cannot be started becomes an error message and a NULL context / a -1 return.
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include <memory>

#include "capture/capture.h"
#include "capture/people.h"
#include "core/thread_pool.h"
#include "io/frame_source.h"
#include "io/params_jsonl.h"
#include "nn/embedded.h"
#include "mtc.h"

// The C header restates bounds of the C++ side; they must agree.
static_assert(MTC_JOINTS == mtc::capture::kJoints, "mtc.h MTC_JOINTS");
static_assert(MTC_MAX_SHAPE == mtc::model::kMaxShape, "mtc.h MTC_MAX_SHAPE");
static_assert(MTC_MAX_EXPR == mtc::model::kMaxExpr, "mtc.h MTC_MAX_EXPR");
static_assert(MTC_NUM_PARTS == mtc::capture::kParts, "mtc.h MTC_NUM_PARTS");
static_assert(int(MTC_PART_BODY) == mtc::io::kPartBody && int(MTC_PART_LEFT_HAND) == mtc::io::kPartLeftHand &&
                  int(MTC_PART_RIGHT_HAND) == mtc::io::kPartRightHand && int(MTC_PART_FACE) == mtc::io::kPartFace &&
                  int(MTC_PART_FEET) == mtc::io::kPartFeet,
              "mtc_part follows io::Part, the order of FrameResult::confidence / seen");

struct mtc_context {
  mtc::ThreadPool* pool = nullptr;
  mtc::capture::Capture cap;
  mtc::ImageU8 frame;
  mtc::capture::FrameResult res;
  std::string error;
  // mtc_create_people: the people's pipeline instead of cap (which is then left uninitialised)
  std::unique_ptr<mtc::capture::People> people;
  std::unique_ptr<mtc::capture::PersonFrame[]> people_out;
  int max_people = 0;
};

namespace {

static void set_err(char* err, size_t n, const std::string& msg) {
  if (err && n > 0) std::snprintf(err, n, "%s", msg.c_str());
}

// The checks both create functions make of CFG; FN names the caller in the message.
bool check_config(const mtc_config* cfg, const std::string& fn, char* err, size_t err_size) {
  if (!cfg) {
    set_err(err, err_size, fn + ": config is NULL");
    return false;
  }
  if (cfg->api_version != MTC_API_VERSION) {
    set_err(err, err_size, fn + ": config api_version " + std::to_string(cfg->api_version) + ", expected " +
                               std::to_string(MTC_API_VERSION) + " (call mtc_config_init first)");
    return false;
  }
  const mtc::Status st = mtc::io::check_frame_size(fn, cfg->width, cfg->height, mtc::io::FrameSourceOptions());
  if (!st.ok()) {
    set_err(err, err_size, st.message());
    return false;
  }
  if (cfg->threads < 1 || cfg->threads > 64) {
    set_err(err, err_size, fn + ": threads " + std::to_string(cfg->threads) + ", expected 1..64");
    return false;
  }
  return true;
}

void fill_result(const mtc::capture::FrameResult& r, mtc_result* res) {
  res->frame = r.frame;
  res->person = r.person ? 1 : 0;
  for (int j = 0; j < MTC_JOINTS; ++j) {
    for (int a = 0; a < 3; ++a) {
      res->theta[j][a] = float(r.theta[j][a]);
      res->joints3d[j][a] = float(r.joints3d[j][a]);
    }
    res->joints2d[j][0] = float(r.joints2d[j][0]);
    res->joints2d[j][1] = float(r.joints2d[j][1]);
  }
  res->num_shape = r.num_shape;
  for (int k = 0; k < MTC_MAX_SHAPE; ++k) res->phi[k] = k < r.num_shape ? float(r.phi[k]) : 0.f;
  res->num_expr = r.num_expr;
  for (int k = 0; k < MTC_MAX_EXPR; ++k) res->sigma[k] = k < r.num_expr ? float(r.sigma[k]) : 0.f;
  for (int a = 0; a < 3; ++a) res->t[a] = float(r.t[a]);
  for (int k = 0; k < MTC_NUM_PARTS; ++k) {
    res->confidence[k] = r.confidence[k];
    res->seen[k] = r.seen[k] ? 1 : 0;
  }
  res->ms_stage1 = r.ms_stage1;
  res->ms_stage2 = r.ms_stage2;
  res->ms_stage3 = r.ms_stage3;
  res->tracked = r.tracked ? 1 : 0;
}

}  // namespace

extern "C" {

void mtc_config_init(mtc_config* cfg) {
  if (!cfg) return;
  std::memset(cfg, 0, sizeof *cfg);
  cfg->api_version = MTC_API_VERSION;
  cfg->models_dir = mtc::nn::default_models_dir();  // "embedded:" in an EMBED=1 build
  cfg->body_net = "full";
  cfg->threads = 1;
  cfg->hands = 1;
  cfg->face = 1;
  cfg->video = 1;
  cfg->track = 1;
}

// Destroys C on every early return of a create function and on a throw (caught by its caller).
struct ContextGuard {
  mtc_context* c;
  ~ContextGuard() {
    if (c) mtc_destroy(c);
  }
};

// CTX's thread pool of cfg->threads; false with the message in ERR when it cannot be had.
static bool start_pool(mtc_context* ctx, const mtc_config* cfg, const std::string& fn, char* err, size_t err_size) {
  ctx->pool = new (std::nothrow) mtc::ThreadPool(cfg->threads);
  if (!ctx->pool || !ctx->pool->status().ok()) {
    set_err(err, err_size, ctx->pool ? fn + ": " + ctx->pool->status().message() : fn + ": out of memory");
    return false;
  }
  return true;
}

// The capture options a checked mtc_config asks for (both create functions).
static mtc::capture::CaptureOptions capture_options(const mtc_config* cfg) {
  mtc::capture::CaptureOptions o;
  o.models_dir = cfg->models_dir ? cfg->models_dir : mtc::nn::default_models_dir();
  o.body_net = cfg->body_net ? cfg->body_net : "full";
  o.focal_px = cfg->focal_px;
  o.upper_body = cfg->upper_body != 0;
  o.hands = cfg->hands != 0;
  o.face = cfg->face != 0;
  o.video = cfg->video != 0;
  o.track = cfg->track != 0;
  return o;
}

static mtc_context* create_(const mtc_config* cfg, char* err, size_t err_size);
static mtc_context* create_people_(const mtc_config* cfg, int max_people, char* err, size_t err_size);

mtc_context* mtc_create(const mtc_config* cfg, char* err, size_t err_size) {
  try {
    return create_(cfg, err, err_size);
  } catch (const std::bad_alloc&) {
    set_err(err, err_size, "mtc_create: out of memory while loading the nets and planning the buffers");
  } catch (const std::exception& e) {
    set_err(err, err_size, std::string("mtc_create: ") + e.what());
  } catch (...) {
    set_err(err, err_size, "mtc_create: unexpected failure");
  }
  return nullptr;
}

static mtc_context* create_(const mtc_config* cfg, char* err, size_t err_size) {
  if (!check_config(cfg, "mtc_create", err, err_size)) return nullptr;
  mtc_context* ctx = new (std::nothrow) mtc_context;
  if (!ctx) {
    set_err(err, err_size, "mtc_create: out of memory");
    return nullptr;
  }
  ContextGuard guard{ctx};
  if (!start_pool(ctx, cfg, "mtc_create", err, err_size)) return nullptr;
  const mtc::capture::CaptureOptions o = capture_options(cfg);
  mtc::Status st;
  try {
    st = ctx->cap.init(o, cfg->width, cfg->height, ctx->pool);
  } catch (const std::bad_alloc&) {
    st = mtc::Status::Errorf("mtc_create: out of memory while loading the nets and planning the buffers for %dx%d "
                             "frames", cfg->width, cfg->height);
  }
  if (!st.ok()) {
    set_err(err, err_size, st.message());
    return nullptr;
  }
  try {
    ctx->frame.reserve(cfg->width, cfg->height, 3);
    ctx->error.reserve(2048);
  } catch (const std::bad_alloc&) {
    set_err(err, err_size, "mtc_create: out of memory for the frame buffer");
    return nullptr;
  }
  guard.c = nullptr;
  return ctx;
}

int mtc_process(mtc_context* ctx, const uint8_t* rgb, size_t stride_bytes, int frame_index, mtc_result* res) {
  if (!ctx || !rgb || !res) return -1;
  if (ctx->people) {
    ctx->error.assign("mtc_process: a context from mtc_create_people takes mtc_process_people");
    return -1;
  }
  const int w = ctx->cap.camera().width, h = ctx->cap.camera().height;
  if (stride_bytes < size_t(w) * 3) {
    ctx->error.assign("mtc_process: stride smaller than 3 x width");
    return -1;
  }
  ctx->frame.reset(w, h, 3);
  for (int y = 0; y < h; ++y) std::memcpy(ctx->frame.row(y), rgb + size_t(y) * stride_bytes, size_t(w) * 3);
  mtc::capture::FrameResult& r = ctx->res;
  mtc::Status st;
  try {
    st = ctx->cap.process(ctx->frame, frame_index, &r);
  } catch (const std::bad_alloc&) {
    st = mtc::Status::Errorf("mtc_process: frame %d: out of memory", frame_index);
  } catch (...) {
    st = mtc::Status::Errorf("mtc_process: frame %d: unexpected failure", frame_index);
  }
  if (!st.ok()) {
    try {
      ctx->error.assign(st.message());  // capacity reserved at create; long messages may allocate
    } catch (...) {
      ctx->error.clear();  // reserved capacity: never throws; the message is lost, not the call
    }
    return -1;
  }
  fill_result(r, res);
  return 0;
}

void mtc_reset(mtc_context* ctx) {
  if (ctx && !ctx->people) ctx->cap.reset();
}

mtc_context* mtc_create_people(const mtc_config* cfg, int max_people, char* err, size_t err_size) {
  try {
    return create_people_(cfg, max_people, err, err_size);
  } catch (const std::bad_alloc&) {
    set_err(err, err_size, "mtc_create_people: out of memory while loading the nets and planning the buffers");
  } catch (const std::exception& e) {
    set_err(err, err_size, std::string("mtc_create_people: ") + e.what());
  } catch (...) {
    set_err(err, err_size, "mtc_create_people: unexpected failure");
  }
  return nullptr;
}

static mtc_context* create_people_(const mtc_config* cfg, int max_people, char* err, size_t err_size) {
  if (max_people < 1 || max_people > MTC_MAX_PEOPLE) {
    set_err(err, err_size,
            "mtc_create_people: max_people " + std::to_string(max_people) + ", expected 1.." +
                std::to_string(MTC_MAX_PEOPLE));
    return nullptr;
  }
  if (!check_config(cfg, "mtc_create_people", err, err_size)) return nullptr;
  mtc_context* ctx = new (std::nothrow) mtc_context;
  if (!ctx) {
    set_err(err, err_size, "mtc_create_people: out of memory");
    return nullptr;
  }
  ContextGuard guard{ctx};
  if (!start_pool(ctx, cfg, "mtc_create_people", err, err_size)) return nullptr;
  const mtc::capture::CaptureOptions o = capture_options(cfg);
  mtc::capture::PeopleOptions po;
  po.max_people = max_people;
  // Video: MoveNet MultiPose is loaded on demand, as `mtc capture` loads it (PeopleOptions::
  // movenet_on_demand): a clip that only ever shows one person never reads its weights, and a
  // clip that shows more loads it once, at the first detection that may hold someone else (the
  // one allocation mtc_process_people can make, mtc.h). Stills: every frame is searched for
  // everyone, which needs MoveNet from the first, so it is loaded here and no call allocates.
  // Slots are all made here (lazy_slots false): a new person allocates nothing.
  po.movenet_on_demand = cfg->video != 0;
  ctx->people.reset(new mtc::capture::People);
  ctx->people_out.reset(new mtc::capture::PersonFrame[size_t(max_people)]);
  ctx->max_people = max_people;
  const mtc::Status st = ctx->people->init(o, po, cfg->width, cfg->height, ctx->pool);
  if (!st.ok()) {
    set_err(err, err_size, st.message());
    return nullptr;
  }
  ctx->frame.reserve(cfg->width, cfg->height, 3);
  ctx->error.reserve(2048);
  guard.c = nullptr;
  return ctx;
}

int mtc_process_people(mtc_context* ctx, const uint8_t* rgb, size_t stride_bytes, int frame_index, mtc_person* people,
                       int capacity, int* n) {
  if (!ctx || !rgb || !people || !n) return -1;
  *n = 0;
  if (!ctx->people) {
    ctx->error.assign("mtc_process_people: a context from mtc_create takes mtc_process (use mtc_create_people)");
    return -1;
  }
  if (capacity < 0) {
    ctx->error.assign("mtc_process_people: negative capacity");
    return -1;
  }
  const int w = ctx->people->first().camera().width, h = ctx->people->first().camera().height;
  if (stride_bytes < size_t(w) * 3) {
    ctx->error.assign("mtc_process_people: stride smaller than 3 x width");
    return -1;
  }
  ctx->frame.reset(w, h, 3);
  for (int y = 0; y < h; ++y) std::memcpy(ctx->frame.row(y), rgb + size_t(y) * stride_bytes, size_t(w) * 3);
  int got = 0;
  mtc::Status st;
  try {
    st = ctx->people->process(ctx->frame, frame_index, ctx->people_out.get(), &got);
  } catch (const std::bad_alloc&) {
    st = mtc::Status::Errorf("mtc_process_people: frame %d: out of memory", frame_index);
  } catch (...) {
    st = mtc::Status::Errorf("mtc_process_people: frame %d: unexpected failure", frame_index);
  }
  if (!st.ok()) {
    try {
      ctx->error.assign(st.message());  // capacity reserved at create; long messages may allocate
    } catch (...) {
      ctx->error.clear();
    }
    return -1;
  }
  // people beyond CAPACITY (the highest ids) are left out
  for (int i = 0; i < got && i < capacity; ++i) {
    const mtc::capture::PersonFrame& pf = ctx->people_out[size_t(i)];
    people[i].person_id = pf.person_id;
    for (int c = 0; c < 4; ++c) people[i].box[c] = pf.box[c];
    fill_result(pf.r, &people[i].result);
  }
  *n = got < capacity ? got : capacity;
  return 0;
}

const char* mtc_last_error(const mtc_context* ctx) { return ctx ? ctx->error.c_str() : "mtc: NULL context"; }

void mtc_destroy(mtc_context* ctx) {
  if (!ctx) return;
  mtc::ThreadPool* pool = ctx->pool;
  delete ctx;  // the pipeline first: it uses the pool
  delete pool;
}

const char* mtc_joint_name(int j) { return j >= 0 && j < MTC_JOINTS ? mtc::capture::kJointNames[j] : ""; }
int mtc_joint_parent(int j) { return j >= 0 && j < MTC_JOINTS ? mtc::capture::kJointParents[j] : -1; }

const char* mtc_version(void) { return MTC_VERSION; }

}  // extern "C"
