// simd_width.cpp — simd_width.hpp
#include "simd_width.hpp"

#include <atomic>

namespace dem {

namespace {

int cpu_width() {
  // the instruction sets each kernel is compiled for (models/contact_simd_avx2.cpp, contact_simd_avx512.cpp, ...)
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("popcnt")) return 0;
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq"))
    return 8;
  return 4;
}

std::atomic<int> max_width{8};

}  // namespace

int simd_width() {
  static const int cpu = cpu_width();
  const int limit = max_width.load(std::memory_order_relaxed);
  int width = cpu;
  while (width > limit) width = width == 8 ? 4 : 0;
  return width;
}

void set_max_simd_width(int width) { max_width.store(width, std::memory_order_relaxed); }

}  // namespace dem
