// io/yuv_rgb_avx2.cpp — io/yuv_rgb.h's row conversion, 16 pixels a step: the scalar loop's integer
// expressions in 32-bit lanes (exact: every product and sum fits), the clamp by saturating packs
// (int32 -> int16 keeps the shifted values, -222..481; int16 -> uint8 clamps to 0..255), and the
// three planes interleaved to RGB8 by byte shuffles; chroma_row's blend and upsampling in 16-bit
// lanes (at most 4 x 1020, exact). The row loops and the scalar remainder are io/yuv_rgb_rows.h's.
#include <immintrin.h>

#include "io/yuv_rgb.h"
#include "io/yuv_rgb_rows.h"

namespace mtc {
namespace io {
namespace detail {
namespace {

// kShuf.m[c][k][i]: the byte of plane k (R, G, B) at byte i of the c-th 16 bytes of 16 RGB
// pixels (pixel (16c + i) / 3 when (16c + i) % 3 == k; -128 zeroes it).
struct Shuffles {
  alignas(16) int8_t m[3][3][16];
};
constexpr Shuffles make_shuffles() {
  Shuffles s{};
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k)
      for (int i = 0; i < 16; ++i) {
        const int g = 16 * c + i;
        s.m[c][k][i] = g % 3 == k ? int8_t(g / 3) : int8_t(-128);
      }
  return s;
}
constexpr Shuffles kShuf = make_shuffles();

inline __m128i load_shuffle(int c, int k) { return _mm_load_si128(reinterpret_cast<const __m128i*>(kShuf.m[c][k])); }

// (v + 2^15) >> 16 of 16 lanes (two vectors, pixels 0-7 and 8-15), saturated to 0..255 in order.
inline __m128i round_pack(__m256i lo, __m256i hi) {
  const __m256i half = _mm256_set1_epi32(1 << 15);
  lo = _mm256_srai_epi32(_mm256_add_epi32(lo, half), 16);
  hi = _mm256_srai_epi32(_mm256_add_epi32(hi, half), 16);
  const __m128i a = _mm_packs_epi32(_mm256_castsi256_si128(lo), _mm256_extracti128_si256(lo, 1));
  const __m128i b = _mm_packs_epi32(_mm256_castsi256_si128(hi), _mm256_extracti128_si256(hi, 1));
  return _mm_packus_epi16(a, b);
}

}  // namespace

int ycc_row_avx2(const uint8_t* y, const int16_t* u16, const int16_t* v16, int w, bool full_range, uint8_t* rgb) {
  const __m256i c128 = _mm256_set1_epi32(128 * 16), c16 = _mm256_set1_epi32(16);
  const __m256i ky = _mm256_set1_epi32(76309);
  const __m256i kr = _mm256_set1_epi32(full_range ? 5743 : 6537);
  const __m256i kgu = _mm256_set1_epi32(full_range ? 1410 : 1605);
  const __m256i kgv = _mm256_set1_epi32(full_range ? 2925 : 3330);
  const __m256i kb = _mm256_set1_epi32(full_range ? 7258 : 8263);
  const __m128i s00 = load_shuffle(0, 0), s01 = load_shuffle(0, 1), s02 = load_shuffle(0, 2);
  const __m128i s10 = load_shuffle(1, 0), s11 = load_shuffle(1, 1), s12 = load_shuffle(1, 2);
  const __m128i s20 = load_shuffle(2, 0), s21 = load_shuffle(2, 1), s22 = load_shuffle(2, 2);
  return ycc_row_simd(w, [&](int x) {
    const __m128i y8 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(y + x));
    __m256i Y[2] = {_mm256_cvtepu8_epi32(y8), _mm256_cvtepu8_epi32(_mm_srli_si128(y8, 8))};
    __m256i r[2], g[2], b[2];
    for (int h = 0; h < 2; ++h) {
      const __m256i U = _mm256_sub_epi32(
          _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(u16 + x + 8 * h))), c128);
      const __m256i V = _mm256_sub_epi32(
          _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(v16 + x + 8 * h))), c128);
      Y[h] = full_range ? _mm256_slli_epi32(Y[h], 16) : _mm256_mullo_epi32(_mm256_sub_epi32(Y[h], c16), ky);
      r[h] = _mm256_add_epi32(Y[h], _mm256_mullo_epi32(kr, V));
      g[h] = _mm256_sub_epi32(_mm256_sub_epi32(Y[h], _mm256_mullo_epi32(kgu, U)), _mm256_mullo_epi32(kgv, V));
      b[h] = _mm256_add_epi32(Y[h], _mm256_mullo_epi32(kb, U));
    }
    const __m128i R = round_pack(r[0], r[1]), G = round_pack(g[0], g[1]), B = round_pack(b[0], b[1]);
    auto chunk = [&](__m128i sr, __m128i sg, __m128i sb) {
      return _mm_or_si128(_mm_or_si128(_mm_shuffle_epi8(R, sr), _mm_shuffle_epi8(G, sg)), _mm_shuffle_epi8(B, sb));
    };
    __m128i* o = reinterpret_cast<__m128i*>(rgb + 3 * x);
    _mm_storeu_si128(o, chunk(s00, s01, s02));
    _mm_storeu_si128(o + 1, chunk(s10, s11, s12));
    _mm_storeu_si128(o + 2, chunk(s20, s21, s22));
  });
}

int chroma_row_avx2(const uint8_t* a, const uint8_t* b, int wa, int n, bool cosited, int16_t* c, int16_t* r) {
  const __m256i ka = _mm256_set1_epi16(int16_t(wa)), kb = _mm256_set1_epi16(int16_t(4 - wa));
  auto blend16 = [&](int k) {
    const __m256i A = _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(a + k)));
    const __m256i B = _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(b + k)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(c + k),
                        _mm256_add_epi16(_mm256_mullo_epi16(ka, A), _mm256_mullo_epi16(kb, B)));
  };
  auto upsample8 = [&](int k) {
    const __m128i prev = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k - 1));
    const __m128i cur = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k));
    const __m128i next = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + k + 1));
    __m128i even, odd;
    if (cosited) {
      even = _mm_slli_epi16(cur, 2);
      odd = _mm_slli_epi16(_mm_add_epi16(cur, next), 1);
    } else {
      const __m128i three = _mm_add_epi16(_mm_add_epi16(cur, cur), cur);
      even = _mm_add_epi16(three, prev);
      odd = _mm_add_epi16(three, next);
    }
    _mm_storeu_si128(reinterpret_cast<__m128i*>(r + 2 * k), _mm_unpacklo_epi16(even, odd));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(r + 2 * k + 8), _mm_unpackhi_epi16(even, odd));
  };
  return chroma_row_simd(n, cosited, c, r, blend16, upsample8);
}

}  // namespace detail
}  // namespace io
}  // namespace mtc
