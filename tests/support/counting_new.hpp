#pragma once
// A replaced global operator new/delete (every form: plain, array, nothrow, aligned, sized) that
// counts the allocations made while a `CountingNew` guard is alive. Include it in exactly one
// translation unit of a test executable (each tests/<layer>/<name>_test.cpp is one): the
// replacement functions are defined here.
//
//   {
//     magctl::test::CountingNew guard;
//     ...                                   // code that must not allocate
//     CHECK(guard.count() == 0);
//   }
//
// Catch2 allocates with the nothrow forms: they are replaced too, so every block is freed by
// the allocator that made it (AddressSanitizer checks the pairing). Eigen's dynamic matrices
// call malloc directly: support/ident_allocations.hpp counts those.

#include <cstddef>
#include <cstdlib>
#include <new>

namespace magctl::test {

namespace detail {
inline bool new_armed = false;
inline long new_count = 0;

inline void* counted_new(std::size_t n) {
  if (new_armed) ++new_count;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;  // NOLINT: the replaced operator's storage
  throw std::bad_alloc();
}
inline void* counted_new(std::size_t n, std::align_val_t a) {
  if (new_armed) ++new_count;
  const auto al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
// Out of line, so that GCC does not pair a visible malloc with a visible free across the
// replaced operators and warn (-Wmismatched-new-delete) about code it cannot see is consistent.
[[gnu::noinline]] inline void counted_delete(void* p) noexcept { std::free(p); }
}  // namespace detail

/// Arms the counter for its lifetime (from zero); guards do not nest.
class CountingNew {
 public:
  CountingNew() noexcept {
    detail::new_count = 0;
    detail::new_armed = true;
  }
  ~CountingNew() { detail::new_armed = false; }
  CountingNew(const CountingNew&) = delete;
  CountingNew& operator=(const CountingNew&) = delete;
  /// operator new calls since the guard was made.
  [[nodiscard]] long count() const noexcept { return detail::new_count; }
};

/// The count of the last guard, after it ended.
[[nodiscard]] inline long counted_allocations() noexcept { return detail::new_count; }

}  // namespace magctl::test

void* operator new(std::size_t n) { return magctl::test::detail::counted_new(n); }
void* operator new[](std::size_t n) { return magctl::test::detail::counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return magctl::test::detail::counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return magctl::test::detail::counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t a) { return magctl::test::detail::counted_new(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return magctl::test::detail::counted_new(n, a); }
void operator delete(void* p) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete[](void* p) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete(void* p, std::size_t) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete[](void* p, std::size_t) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete(void* p, std::align_val_t) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { magctl::test::detail::counted_delete(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { magctl::test::detail::counted_delete(p); }
