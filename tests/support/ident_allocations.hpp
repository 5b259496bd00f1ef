#pragma once
// Counting allocator hooks for the identification tests' "never allocates" checks, included
// as "support/ident_allocations.hpp" by exactly one translation unit of a test executable
// (each tests/<layer>/<name>_test.cpp is one): it defines malloc, calloc, realloc and
// aligned_alloc, forwarding to glibc's __libc_* entry points. Eigen's dynamic matrices call
// malloc directly and operator new ends in malloc, so every heap allocation is seen.
//
// Under AddressSanitizer, which owns malloc, the hooks are left out and
// MAGCTL_TEST_COUNT_MALLOC is 0: tests then skip their allocation checks.
//
//   magctl::test::start_counting_allocations();
//   ...                                              // code that must not allocate
//   CHECK(magctl::test::stop_counting_allocations() == 0);

#include <cstddef>

#if defined(__SANITIZE_ADDRESS__)
#define MAGCTL_TEST_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MAGCTL_TEST_COUNT_MALLOC 0
#endif
#endif
#ifndef MAGCTL_TEST_COUNT_MALLOC
#define MAGCTL_TEST_COUNT_MALLOC 1
#endif

namespace magctl::test::detail {
inline bool counting_allocations = false;
inline long allocations = 0;
}  // namespace magctl::test::detail

namespace magctl::test {

/// Sets the count to zero and counts every malloc-family call from now on.
inline void start_counting_allocations() noexcept {
  detail::allocations = 0;
  detail::counting_allocations = true;
}

/// Stops counting; returns the calls counted since `start_counting_allocations()`.
inline long stop_counting_allocations() noexcept {
  detail::counting_allocations = false;
  return detail::allocations;
}

}  // namespace magctl::test

#if MAGCTL_TEST_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void* malloc(std::size_t n) {
  if (magctl::test::detail::counting_allocations) ++magctl::test::detail::allocations;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  if (magctl::test::detail::counting_allocations) ++magctl::test::detail::allocations;
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  if (magctl::test::detail::counting_allocations) ++magctl::test::detail::allocations;
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  if (magctl::test::detail::counting_allocations) ++magctl::test::detail::allocations;
  return __libc_memalign(a, n);
}
}
#endif
