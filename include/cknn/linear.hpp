#pragma once
// cknn/linear.hpp -- brute-force search with kd_tree's interface: the reference the tests trust.
//
// Values live in an append-only sequence of chunks that never move (chunk c holds 64 * 2^c
// entries), so that queries scan without a lock while inserts append. Every query computes the
// distance to every stored key; use it as an oracle, for tiny sets, or as a benchmark baseline.
// It uses the same space protocol and result sets as kd_tree, so equal inputs give bit-equal
// distances.
//
// Thread contract: under `concurrent`, inserts are serialised by a spin lock and queries are
// wait-free (a value becomes visible with a release store of the count); under `locked`, a
// std::shared_mutex; under `single_thread`, nothing. clear() and destruction are never
// thread-safe.
//
//   cknn::linear<Eigen::Vector3d, cknn::l2<3>> oracle;
//   oracle.insert(p);
//   auto n = oracle.nearest(q);
#include <array>
#include <bit>
#include <cstddef>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <shared_mutex>
#include <utility>
#include <vector>

#include "detail/results.hpp"
#include "detail/sync.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "space.hpp"

namespace cknn {

template <class T, class Space, class KeyOf = std::identity, class Policy = concurrent>
class linear {
  static_assert(space<Space>, "cknn: Space does not satisfy cknn::space (see cknn/space.hpp)");
  using traits = detail::policy_traits<Policy>;
  using scalar = typename Space::scalar;
  template <class X>
  using cell = typename traits::template cell_type<X>;

 public:
  using value_type = T;
  using space_type = Space;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = neighbor<T, distance_type>;

  explicit linear(Space space = {}, KeyOf key_of = {})
      : space_(std::move(space)), key_of_(std::move(key_of)), dim_(space_.dimension()) {}
  linear(const linear&) = delete;
  linear& operator=(const linear&) = delete;
  ~linear() { release(); }

  /// Throws: std::invalid_argument for an invalid key (nothing changes); std::bad_alloc.
  void insert(const T& value) {
    detail::scratch<scalar> flat(dim_);
    space_.encode(std::invoke(key_of_, value), flat.data());
    std::lock_guard structure(structure_lock_);
    std::lock_guard appender(insert_lock_);
    const std::size_t n = count_.load(std::memory_order_relaxed);  // guarded by insert_lock_
    const auto [c, i] = locate(n);
    chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // guarded by insert_lock_
    if (!ch) {
      ch = new chunk(capacity(c), dim_);
      // relaxed: readers only touch chunk c after acquiring a count that covers it, and that
      // count is released below, after this store ([count.publish]).
      chunks_[c].store(ch, std::memory_order_relaxed);
    }
    ::new (ch->values() + i) T(value);
    std::copy(flat.data(), flat.data() + dim_, ch->keys.get() + i * dim_);
    // [count.publish] release: entry n is complete; pairs with [count.read].
    count_.store(n + 1, std::memory_order_release);  // LINEARIZES insert
  }

  std::size_t size() const noexcept { return count_.load(std::memory_order_acquire); }  // [count.read]
  bool empty() const noexcept { return size() == 0; }
  const Space& space() const noexcept { return space_; }

  std::optional<neighbor_type> nearest(const key_type& key) const {
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    detail::nearest_one<Space, T> set;
    scan(q.data(), set);
    return set.finish(space_);
  }
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out) const {
    nearest(key, k, std::numeric_limits<distance_type>::infinity(), out);
  }
  void nearest(const key_type& key, std::size_t k, distance_type radius,
               std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    std::shared_lock guard(structure_lock_);
    detail::k_nearest<Space, T> set{space_, k, radius, out};
    scan(q.data(), set);
    set.finish();
  }
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    detail::within_radius<Space, T> set{space_, radius, out};
    scan(q.data(), set);
    set.finish();
  }
  template <class F>
  void for_each(F&& f) const {
    std::shared_lock guard(structure_lock_);
    each([&](const scalar*, const T& v) { f(v); });
  }
  /// Never thread-safe.
  void clear() {
    release();
    count_.store(0, std::memory_order_relaxed);  // clear is never concurrent
  }

 private:
  static constexpr std::size_t first_chunk = 64;
  static constexpr std::size_t max_chunks = 48;
  static std::size_t capacity(std::size_t c) noexcept { return first_chunk << c; }
  /// Chunk and slot of entry n: chunk c starts at first_chunk * (2^c - 1).
  static std::pair<std::size_t, std::size_t> locate(std::size_t n) noexcept {
    const std::size_t c = static_cast<std::size_t>(std::bit_width(n / first_chunk + 1)) - 1;
    return {c, n - first_chunk * ((std::size_t{1} << c) - 1)};
  }

  struct chunk {
    chunk(std::size_t cap, std::size_t dim)
        : keys(std::make_unique<scalar[]>(cap * dim)),
          storage(static_cast<std::byte*>(::operator new(cap * sizeof(T), std::align_val_t{alignof(T)}))) {}
    ~chunk() { ::operator delete(storage, std::align_val_t{alignof(T)}); }
    T* values() noexcept { return std::launder(reinterpret_cast<T*>(storage)); }
    std::unique_ptr<scalar[]> keys;
    std::byte* storage;
  };

  template <class F>
  void each(F&& f) const {
    const std::size_t n = count_.load(std::memory_order_acquire);  // [count.read]
    for (std::size_t c = 0, done = 0; done < n; ++c) {
      chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // covered by [count.read]
      const std::size_t m = std::min(capacity(c), n - done);
      const scalar* k = ch->keys.get();
      const T* v = ch->values();
      for (std::size_t i = 0; i < m; ++i, k += dim_) f(k, v[i]);
      done += m;
    }
  }
  template <class Set>
  void scan(const scalar* q, Set& set) const {
    each([&](const scalar* k, const T& v) { set.offer(detail::reduced_distance(space_, q, k, set.cap()), v); });
  }
  void release() noexcept {
    const std::size_t n = count_.load(std::memory_order_relaxed);  // teardown or clear: not concurrent
    for (std::size_t c = 0, done = 0; c < max_chunks; ++c) {
      chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // teardown or clear: not concurrent
      if (!ch) continue;
      const std::size_t m = std::min(capacity(c), n - std::min(n, done));
      for (std::size_t i = 0; i < m; ++i) ch->values()[i].~T();
      done += capacity(c);
      delete ch;
      chunks_[c].store(nullptr, std::memory_order_relaxed);  // teardown or clear: not concurrent
    }
  }

  Space space_;
  [[no_unique_address]] KeyOf key_of_;
  std::size_t dim_;
  std::array<cell<chunk*>, max_chunks> chunks_{};  // written under insert_lock_, see insert
  cell<std::size_t> count_{0};                     // [count.publish]/[count.read]
  typename traits::leaf_lock insert_lock_;         // serialises concurrent inserts
  mutable typename traits::structure_lock structure_lock_;
};

}  // namespace cknn
