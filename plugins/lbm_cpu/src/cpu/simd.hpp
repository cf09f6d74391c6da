// A minimal SIMD float type for the CPU kernel: lattice.hpp's templates are instantiated with it
// so one call of collide() updates kWidth cells along x at once. GCC/clang vector extensions;
// the width follows the instruction set the core is compiled for (RHEO_LBM_CPU_ARCH).
#pragma once

#include <immintrin.h>

#include <cstring>

namespace rheo::lbm::cpu {

#if defined(__AVX512F__)
inline constexpr int kWidth = 16;
#elif defined(__AVX__)
inline constexpr int kWidth = 8;
#else
inline constexpr int kWidth = 4;
#endif

struct VFloat {
  typedef float Raw __attribute__((vector_size(kWidth * sizeof(float))));
  Raw v;

  VFloat() = default;
  VFloat(float s) : v(Raw{} + s) {}  // NOLINT: implicit broadcast, as lattice.hpp writes T(1.0f)
  explicit VFloat(Raw r) : v(r) {}

  static VFloat load(const float* p) {  // p aligned to kWidth floats
    VFloat r;
    std::memcpy(&r.v, __builtin_assume_aligned(p, kWidth * sizeof(float)), sizeof r.v);
    return r;
  }
  static VFloat loadu(const float* p) {  // any alignment
    VFloat r;
    std::memcpy(&r.v, p, sizeof r.v);
    return r;
  }
  void store(float* p) const { std::memcpy(__builtin_assume_aligned(p, kWidth * sizeof(float)), &v, sizeof v); }
  // Non-temporal store: the destination grid is not read again before it leaves the cache, so
  // writing around the cache saves the read-for-ownership transfer (REFERENCES.md section 6).
  void stream(float* p) const {
#if defined(__AVX512F__)
    _mm512_stream_ps(p, (__m512)(v));
#elif defined(__AVX__)
    _mm256_stream_ps(p, (__m256)(v));
#else
    _mm_stream_ps(p, (__m128)(v));
#endif
  }
};

inline VFloat operator+(VFloat a, VFloat b) { return VFloat(a.v + b.v); }
inline VFloat operator-(VFloat a, VFloat b) { return VFloat(a.v - b.v); }
inline VFloat operator*(VFloat a, VFloat b) { return VFloat(a.v * b.v); }
inline VFloat operator/(VFloat a, VFloat b) { return VFloat(a.v / b.v); }
inline VFloat operator-(VFloat a) { return VFloat(-a.v); }

// Found by argument-dependent lookup from lattice.hpp's unqualified lattice_sqrt() calls.
inline VFloat lattice_sqrt(VFloat a) {
#if defined(__AVX512F__)
  // the masked form with the input as pass-through avoids GCC 12's -Wmaybe-uninitialized false positive
  return VFloat((VFloat::Raw)(_mm512_mask_sqrt_ps((__m512)(a.v), __mmask16(0xFFFF), (__m512)(a.v))));
#elif defined(__AVX__)
  return VFloat((VFloat::Raw)(_mm256_sqrt_ps((__m256)(a.v))));
#else
  return VFloat((VFloat::Raw)(_mm_sqrt_ps((__m128)(a.v))));
#endif
}

// minps / maxps: (a < b) ? a : b and (a > b) ? a : b per lane, as lattice_min / lattice_max.
inline VFloat lattice_min(VFloat a, VFloat b) {
#if defined(__AVX512F__)
  return VFloat((VFloat::Raw)_mm512_mask_min_ps((__m512)a.v, __mmask16(0xFFFF), (__m512)a.v, (__m512)b.v));
#elif defined(__AVX__)
  return VFloat((VFloat::Raw)_mm256_min_ps((__m256)a.v, (__m256)b.v));
#else
  return VFloat((VFloat::Raw)_mm_min_ps((__m128)a.v, (__m128)b.v));
#endif
}
inline VFloat lattice_max(VFloat a, VFloat b) {
#if defined(__AVX512F__)
  return VFloat((VFloat::Raw)_mm512_mask_max_ps((__m512)a.v, __mmask16(0xFFFF), (__m512)a.v, (__m512)b.v));
#elif defined(__AVX__)
  return VFloat((VFloat::Raw)_mm256_max_ps((__m256)a.v, (__m256)b.v));
#else
  return VFloat((VFloat::Raw)_mm_max_ps((__m128)a.v, (__m128)b.v));
#endif
}

inline void store_fence() { _mm_sfence(); }

}  // namespace rheo::lbm::cpu
