#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// The operation-sequence fuzzer's harness: `run_ops<Space, Policy, LeafSize>(bytes)` decodes bytes
// into inserts, bulk inserts, erases (one, by range, by predicate), queries (nearest, k-nearest,
// with a radius, within, approximate), clear and moves on a kd_tree, and checks every step against
// cknn::linear (same space, single_thread) holding the same values. Keys come from small grids so
// that ties, duplicates and keys on split planes are common; invalid inputs (non-finite keys,
// non-unit quaternions, negative or NaN radius and eps) must throw std::invalid_argument and leave
// the tree unchanged. Any disagreement prints what differed and aborts (a libFuzzer crash, or a
// failing fuzz_ops_replay). Contract: bytes are arbitrary; a run is deterministic but for the
// thread interleaving of a multi-threaded bulk insert under `concurrent` (whose outcome is not).
#include <cknn/cknn.hpp>
#include <cknn/inspect.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace cknn_fuzz {

/// Aborts with a message when a check fails.
[[noreturn]] inline void fail(const std::string& what) {
  std::fprintf(stderr, "fuzz_ops: CHECK FAILED: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}
#define FUZZ_CHECK(cond, msg)                                          \
  do {                                                                 \
    if (!(cond)) ::cknn_fuzz::fail(std::string(#cond " -- ") + (msg)); \
  } while (0)

/// The input bytes, read front to back; reads past the end give 0.
struct reader {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t byte() {
    if (n == 0) return 0;
    --n;
    return *p++;
  }
  bool done() const { return n == 0; }
};

inline constexpr double grid5[] = {-1, -0.5, 0, 0.5, 1};
inline double grid_coordinate(reader& r) { return grid5[r.byte() % 5]; }
/// A scalar that is not finite: NaN, +inf or -inf.
inline double bad_scalar(reader& r) {
  switch (r.byte() % 3) {
    case 0:
      return std::numeric_limits<double>::quiet_NaN();
    case 1:
      return std::numeric_limits<double>::infinity();
    default:
      return -std::numeric_limits<double>::infinity();
  }
}

/// Grid keys and invalid keys, per space.
template <class Space>
struct keys;

template <class Space>
requires requires {
  typename Space::key_type::Scalar;
  Space::key_type::RowsAtCompileTime;
}
struct keys<Space> {
  static Space make() {
    if constexpr (Space::key_type::RowsAtCompileTime == Eigen::Dynamic)
      return Space{4};
    else
      return Space{};
  }
  static typename Space::key_type key(const Space& s, reader& r) {
    typename Space::key_type k(static_cast<Eigen::Index>(s.dimension()));
    for (Eigen::Index i = 0; i < k.size(); ++i) k[i] = grid_coordinate(r);
    return k;
  }
  static typename Space::key_type invalid(const Space& s, reader& r) {
    auto k = key(s, r);
    k[static_cast<Eigen::Index>(r.byte() % k.size())] = bad_scalar(r);
    return k;
  }
};

template <>
struct keys<cknn::so2<>> {
  static cknn::so2<> make() { return {}; }
  /// Multiples of pi / 4 in [-2 pi, 2 pi]: both +pi and -pi, and angles a turn apart.
  static double key(const cknn::so2<>&, reader& r) {
    return (r.byte() % 17 - 8) * std::numbers::pi / 4;
  }
  static double invalid(const cknn::so2<>&, reader& r) { return bad_scalar(r); }
};

template <>
struct keys<cknn::so3<>> {
  static cknn::so3<> make() { return {}; }
  /// Components from the symmetric grid, normalised: q and -q both occur, as do keys with two
  /// or more components of equal largest magnitude.
  static Eigen::Quaterniond key(const cknn::so3<>&, reader& r) {
    double c[4];
    for (double& x : c) x = grid_coordinate(r);
    const double n = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]);
    if (n == 0) return Eigen::Quaterniond::Identity();
    return Eigen::Quaterniond(c[0] / n, c[1] / n, c[2] / n, c[3] / n);
  }
  /// A non-unit quaternion, or one with a non-finite component.
  static Eigen::Quaterniond invalid(const cknn::so3<>& s, reader& r) {
    Eigen::Quaterniond q = key(s, r);
    if (r.byte() % 2)
      q.coeffs()[r.byte() % 4] = bad_scalar(r);
    else
      q.coeffs() *= 1.5;
    return q;
  }
};

template <class... Spaces>
struct keys<cknn::cartesian<Spaces...>> {
  using space = cknn::cartesian<Spaces...>;
  static space make() {
    std::array<double, sizeof...(Spaces)> w{};
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = i == 0 ? 1.0 : 0.5 * double(i + 1);
    return space{std::tuple<Spaces...>{keys<Spaces>::make()...}, w};
  }
  static typename space::key_type key(const space& s, reader& r) {
    return [&]<std::size_t... I>(std::index_sequence<I...>) {
      typename space::key_type k;
      ((std::get<I>(k) = keys<Spaces>::key(s.template component<I>(), r)), ...);
      return k;
    }
    (std::index_sequence_for<Spaces...>{});
  }
  static typename space::key_type invalid(const space& s, reader& r) {
    auto k = key(s, r);
    const std::size_t which = r.byte() % sizeof...(Spaces);
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      ((I == which ? void(std::get<I>(k) = keys<Spaces>::invalid(s.template component<I>(), r))
                   : void()),
       ...);
    }
    (std::index_sequence_for<Spaces...>{});
    return k;
  }
};

/// A stored value: a key and an id unique to the item (equal items are copies of one item).
template <class Key>
struct item {
  Key key;
  std::uint32_t id;
  friend bool operator==(const item& a, const item& b) { return a.id == b.id; }
};
struct key_of {
  template <class Key>
  const Key& operator()(const item<Key>& v) const {
    return v.key;
  }
};

template <class Space, class Policy, std::size_t LeafSize>
class harness {
 public:
  using key_type = typename Space::key_type;
  using value = item<key_type>;
  using tree_type = cknn::kd_tree<value, Space, key_of, Policy, LeafSize>;
  using oracle_type = cknn::linear<value, Space, key_of, cknn::single_thread>;
  using neighbor = typename tree_type::neighbor_type;

  explicit harness(reader r)
      : r_(r),
        space_(keys<Space>::make()),
        tree_(std::make_unique<tree_type>(space_)),
        oracle_(space_) {}

  void run() {
    for (std::size_t step = 0; !r_.done() && step < 512; ++step) {
      step_ = step;
      one_op();
    }
    check_state("end");
  }

 private:
  reader r_;
  Space space_;
  std::unique_ptr<tree_type> tree_;
  oracle_type oracle_;
  std::vector<value> made_;  // every item made, inserted or not
  std::uint32_t next_id_ = 0;
  std::size_t step_ = 0;

  std::string where(const char* op) const {
    return std::string(op) + " at step " + std::to_string(step_);
  }

  key_type key() { return keys<Space>::key(space_, r_); }
  value fresh() { return value{key(), next_id_++}; }
  /// A new item, or (often) one made before, so that values are inserted and erased twice.
  value pick() {
    if (made_.empty() || r_.byte() % 4 == 0) {
      made_.push_back(fresh());
      return made_.back();
    }
    return made_[r_.byte() % made_.size()];
  }
  double radius() {
    const std::uint8_t b = r_.byte();
    switch (b % 8) {
      case 0:
        return 0;
      case 1:
        return std::numeric_limits<double>::infinity();
      case 2:
      case 3: {  // exactly a distance between grid keys: values on the sphere are common
        const key_type a = key(), c = key();
        return space_.distance(a, c);
      }
      default:
        return 0.25 * double(b / 8 % 12);
    }
  }
  std::size_t k() {
    const std::uint8_t b = r_.byte();
    return b % 16 == 15 ? 250 + std::size_t(b / 16) : std::size_t(b % 12);  // beyond 256 too
  }

  /// The stored-form distance, as both structures compute it.
  double stored_distance(const key_type& a, const key_type& b) const {
    std::vector<double> x(space_.dimension()), y(space_.dimension());
    space_.encode(a, x.data());
    space_.encode(b, y.data());
    return space_.unreduce(space_.rdistance(x.data(), y.data()));
  }

  template <class S>
  static std::vector<std::uint32_t> ids_of(const S& s) {
    std::vector<std::uint32_t> ids;
    s.for_each([&](const value& v) { ids.push_back(v.id); });
    std::sort(ids.begin(), ids.end());
    return ids;
  }

  void check_state(const char* op) {
    FUZZ_CHECK(tree_->size() == oracle_.size(), where(op) + ": size " +
                                                    std::to_string(tree_->size()) + ", oracle " +
                                                    std::to_string(oracle_.size()));
    try {
      cknn::verify(*tree_);
    } catch (const std::logic_error& e) {
      fail(where(op) + ": verify: " + e.what());
    }
    FUZZ_CHECK(ids_of(*tree_) == ids_of(oracle_), where(op) + ": stored values differ");
  }

  /// Every returned value is live (as a multiset) and at its returned distance.
  void check_members(const char* op, const key_type& q, const std::vector<neighbor>& got) {
    std::vector<std::uint32_t> live = ids_of(oracle_), ids;
    for (const neighbor& n : got) {
      FUZZ_CHECK(stored_distance(q, n.value.key) == n.distance,
                 where(op) + ": returned distance is not the value's");
      ids.push_back(n.value.id);
    }
    std::sort(ids.begin(), ids.end());
    FUZZ_CHECK(std::includes(live.begin(), live.end(), ids.begin(), ids.end()),
               where(op) + ": a returned value is not stored (or returned too often)");
  }
  void check_same(const char* op, const key_type& q, const std::vector<neighbor>& got,
                  const std::vector<neighbor>& want) {
    FUZZ_CHECK(got.size() == want.size(), where(op) + ": " + std::to_string(got.size()) +
                                              " results, oracle " + std::to_string(want.size()));
    for (std::size_t i = 0; i < got.size(); ++i)
      FUZZ_CHECK(got[i].distance == want[i].distance,
                 where(op) + ": rank " + std::to_string(i) + " distance differs");
    check_members(op, q, got);
  }

  struct shape {
    std::size_t values, erased_slots, leaves, branches, depth;
    bool operator==(const shape&) const = default;
  };
  shape shape_of() const {
    const cknn::tree_stats s = cknn::stats(*tree_);
    return {s.values, s.erased_slots, s.leaves, s.branches, s.depth};
  }
  /// f() must throw std::invalid_argument and change nothing.
  template <class F>
  void expect_invalid(const char* op, F&& f) {
    const shape before = shape_of();
    bool threw = false;
    try {
      f();
    } catch (const std::invalid_argument&) {
      threw = true;
    }
    FUZZ_CHECK(threw, where(op) + ": no std::invalid_argument");
    FUZZ_CHECK(shape_of() == before, where(op) + ": the tree changed");
    check_state(op);
  }

  void one_op() {
    std::vector<neighbor> got, want;
    switch (r_.byte() % 16) {
      case 0: {  // insert a new item
        made_.push_back(fresh());
        tree_->insert(made_.back());
        oracle_.insert(made_.back());
        check_state("insert");
        break;
      }
      case 1: {  // insert an item again (possibly one still stored)
        const value v = pick();
        tree_->insert(v);
        oracle_.insert(v);
        check_state("insert again");
        break;
      }
      case 2: {  // bulk insert, on 1 to 3 threads; into an empty tree it builds
        std::vector<value> vs(r_.byte() % 48);
        for (value& v : vs) v = pick();
        const std::size_t threads = 1 + r_.byte() % 3;
        tree_->insert(vs, threads);
        for (const value& v : vs) oracle_.insert(v);
        check_state("bulk insert");
        break;
      }
      case 3: {  // erase one (present, erased already, or never inserted)
        const value v = pick();
        FUZZ_CHECK(tree_->erase(v) == oracle_.erase(v), where("erase") + ": results differ");
        check_state("erase");
        break;
      }
      case 4: {  // erase a range, values listed twice or absent among them
        std::vector<value> vs(r_.byte() % 12);
        for (value& v : vs) v = pick();
        std::size_t want_n = 0;
        const std::size_t got_n = tree_->erase(vs);
        for (const value& v : vs) want_n += oracle_.erase(v);
        FUZZ_CHECK(got_n == want_n, where("range erase") + ": counts differ");
        check_state("range erase");
        break;
      }
      case 5: {  // erase_if, by id or by distance to a key
        const std::uint32_t m = 1 + r_.byte() % 4, rem = r_.byte() % m;
        const bool by_distance = r_.byte() % 2;
        const key_type centre = key();
        const double rad = 0.5 * (r_.byte() % 4);
        auto pred = [&](const value& v) {
          return by_distance ? space_.distance(v.key, centre) <= rad : v.id % m == rem;
        };
        std::vector<value> matching;
        oracle_.for_each([&](const value& v) {
          if (pred(v)) matching.push_back(v);
        });
        const std::size_t got_n = tree_->erase_if(pred);
        for (const value& v : matching) FUZZ_CHECK(oracle_.erase(v), "oracle erase");
        FUZZ_CHECK(got_n == matching.size(), where("erase_if") + ": counts differ");
        check_state("erase_if");
        break;
      }
      case 6: {  // nearest
        const key_type q = key();
        const auto a = tree_->nearest(q);
        const auto b = oracle_.nearest(q);
        FUZZ_CHECK(a.has_value() == b.has_value(), where("nearest") + ": presence differs");
        if (a) {
          FUZZ_CHECK(a->distance == b->distance, where("nearest") + ": distance differs");
          check_members("nearest", q, {*a});
        }
        break;
      }
      case 7: {  // k nearest
        const key_type q = key();
        const std::size_t kk = k();
        tree_->nearest(q, kk, got);
        oracle_.nearest(q, kk, want);
        check_same("k-nearest", q, got, want);
        break;
      }
      case 8: {  // k nearest within a radius
        const key_type q = key();
        const std::size_t kk = k();
        const double rad = radius();
        tree_->nearest(q, kk, rad, got);
        oracle_.nearest(q, kk, rad, want);
        check_same("k-nearest radius", q, got, want);
        break;
      }
      case 9: {  // within: the same multiset of values
        const key_type q = key();
        const double rad = radius();
        tree_->within(q, rad, got);
        oracle_.within(q, rad, want);
        check_same("within", q, got, want);
        auto by_id = [](const neighbor& x, const neighbor& y) { return x.value.id < y.value.id; };
        std::sort(got.begin(), got.end(), by_id);
        std::sort(want.begin(), want.end(), by_id);
        for (std::size_t i = 0; i < got.size(); ++i)
          FUZZ_CHECK(got[i].value.id == want[i].value.id, where("within") + ": values differ");
        break;
      }
      case 10: {  // approximate k nearest (optionally within a radius)
        const key_type q = key();
        const std::size_t kk = k();
        static constexpr double epss[] = {0.01, 0.1, 0.5,
                                          1,    3,   std::numeric_limits<double>::infinity()};
        const double eps = epss[r_.byte() % 6];
        const double rad = r_.byte() % 2 ? radius() : std::numeric_limits<double>::infinity();
        tree_->nearest(q, kk, rad, got, eps);
        oracle_.nearest(q, kk, rad, want);
        FUZZ_CHECK(got.size() == want.size(), where("eps") + ": counts differ");
        for (std::size_t i = 0; i < got.size(); ++i) {
          FUZZ_CHECK(got[i].distance >= want[i].distance, where("eps") + ": beats the exact");
          FUZZ_CHECK(got[i].distance <= rad, where("eps") + ": beyond the radius");
          // (1 + eps) * 0 is NaN for eps = inf: then there is no bound.
          const double bound = (1 + eps) * want[i].distance * (1 + 1e-12);
          FUZZ_CHECK(std::isinf(eps) || got[i].distance <= bound,
                     where("eps") + ": rank " + std::to_string(i) + " at " +
                         std::to_string(got[i].distance) + ", exact " +
                         std::to_string(want[i].distance) + ", eps " + std::to_string(eps));
          FUZZ_CHECK(i == 0 || got[i - 1].distance <= got[i].distance, where("eps") + ": order");
        }
        check_members("eps", q, got);
        break;
      }
      case 11: {  // clear (rarely: it discards what the input built)
        if (r_.byte() % 4 != 0) break;
        tree_->clear();
        oracle_.clear();
        check_state("clear");
        break;
      }
      case 12: {  // move construct or move assign; the moved-from tree is empty and usable
        std::unique_ptr<tree_type> other;
        if (r_.byte() % 2) {
          other = std::make_unique<tree_type>(std::move(*tree_));
        } else {
          other = std::make_unique<tree_type>(space_);
          for (int i = r_.byte() % 5; i > 0; --i) other->insert(fresh());  // replaced below
          *other = std::move(*tree_);
        }
        FUZZ_CHECK(tree_->size() == 0 && ids_of(*tree_).empty(), where("move") + ": not empty");
        cknn::verify(*tree_);
        const value v = fresh();
        tree_->insert(v);
        FUZZ_CHECK(tree_->nearest(v.key) && tree_->nearest(v.key)->value.id == v.id,
                   where("move") + ": moved-from tree not usable");
        if (r_.byte() % 2) {
          tree_ = std::move(other);
        } else {  // move assign back into the used moved-from tree
          *tree_ = std::move(*other);
          FUZZ_CHECK(other->size() == 0, where("move") + ": source not empty");
        }
        check_state("move");
        break;
      }
      case 13: {  // invalid keys: insert, bulk insert, erase, range erase, queries
        const key_type bad = keys<Space>::invalid(space_, r_);
        const value v{bad, next_id_++};
        switch (r_.byte() % 6) {
          case 0:
            expect_invalid("invalid insert", [&] { tree_->insert(v); });
            break;
          case 1: {
            std::vector<value> vs(1 + r_.byte() % 8);
            for (value& x : vs) x = pick();
            vs[r_.byte() % vs.size()] = v;
            const std::size_t threads = 1 + r_.byte() % 3;
            expect_invalid("invalid bulk insert", [&] { tree_->insert(vs, threads); });
            break;
          }
          case 2:
            expect_invalid("invalid erase", [&] { tree_->erase(v); });
            break;
          case 3: {
            std::vector<value> vs(1 + r_.byte() % 8);
            for (value& x : vs) x = pick();
            vs[r_.byte() % vs.size()] = v;
            expect_invalid("invalid range erase", [&] { tree_->erase(vs); });
            break;
          }
          case 4:
            expect_invalid("invalid nearest", [&] { (void)tree_->nearest(bad); });
            break;
          default:
            expect_invalid("invalid within", [&] { tree_->within(bad, 1.0, got); });
            expect_invalid("invalid k-nearest", [&] { tree_->nearest(bad, 3, got); });
        }
        break;
      }
      case 14: {  // invalid radius or eps: negative, NaN
        const key_type q = key();
        const double bad = r_.byte() % 2 ? -0.5 : std::numeric_limits<double>::quiet_NaN();
        switch (r_.byte() % 4) {
          case 0:
            expect_invalid("bad radius within", [&] { tree_->within(q, bad, got); });
            break;
          case 1:
            expect_invalid("bad radius k-nearest", [&] { tree_->nearest(q, 3, bad, got); });
            break;
          case 2:
            expect_invalid("bad eps", [&] { tree_->nearest(q, 3, got, bad); });
            break;
          default:
            expect_invalid("bad eps radius", [&] { tree_->nearest(q, 3, 1.0, got, bad); });
        }
        break;
      }
      default: {  // erase, by a new item that shares a stored value's key (absent: other id)
        if (made_.empty()) break;
        const value v{made_[r_.byte() % made_.size()].key, next_id_++};
        FUZZ_CHECK(!tree_->erase(v) && !oracle_.erase(v), where("erase by key") + ": erased");
        check_state("erase by key");
      }
    }
  }
};

template <class Space, class Policy, std::size_t LeafSize>
void run_ops(reader r) {
  harness<Space, Policy, LeafSize>{r}.run();
}

/// Runs `bytes` on Space: the first byte chooses the policy and the leaf size.
template <class Space>
void run_space(reader r) {
  const std::uint8_t b = r.byte();
  const bool small = (b / 3) % 2;
  switch (b % 3) {
    case 0:
      return small ? run_ops<Space, cknn::concurrent, 2>(r)
                   : run_ops<Space, cknn::concurrent, cknn::default_leaf_size>(r);
    case 1:
      return small ? run_ops<Space, cknn::locked, 2>(r)
                   : run_ops<Space, cknn::locked, cknn::default_leaf_size>(r);
    default:
      return small ? run_ops<Space, cknn::single_thread, 3>(r)
                   : run_ops<Space, cknn::single_thread, cknn::default_leaf_size>(r);
  }
}

/// The spaces, by the input's first byte (modulo their number).
inline constexpr std::size_t space_count = 10;
void run_l1(reader r);
void run_l2(reader r);
void run_linf(reader r);
void run_lp3(reader r);
void run_l2_dynamic(reader r);
void run_so2(reader r);
void run_so3(reader r);
void run_se2(reader r);
void run_se3(reader r);
void run_so3_l2(reader r);

}  // namespace cknn_fuzz
