// SPDX-License-Identifier: BSD-3-Clause
// linear, the brute-force oracle: erase with kd_tree's semantics, moves, and erase beside
// concurrent inserts and queries.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <latch>
#include <thread>
#include <type_traits>

namespace {

using namespace cknn_test;

struct tagged {
  int id;
  Eigen::Vector3d p;
  bool operator==(const tagged& o) const { return id == o.id; }
};
struct key_of_tagged {
  const Eigen::Vector3d& operator()(const tagged& t) const { return t.p; }
};

template <class Policy>
class linear_structure : public ::testing::Test {
 protected:
  using tagged_t = cknn::linear<tagged, cknn::l2<3>, key_of_tagged, Policy>;
  using point_t = cknn::linear<Eigen::Vector3d, cknn::l2<3>, std::identity, Policy>;

  static std::vector<int> ids(const tagged_t& s) {
    std::vector<int> out;
    s.for_each([&](const tagged& t) { out.push_back(t.id); });
    std::sort(out.begin(), out.end());
    return out;
  }
};
using policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(linear_structure, policies);

TYPED_TEST(linear_structure, is_movable_and_not_copyable) {
  using s = typename TestFixture::tagged_t;
  static_assert(!std::is_copy_constructible_v<s> && !std::is_copy_assignable_v<s>);
  static_assert(std::is_nothrow_move_constructible_v<s> && std::is_nothrow_move_assignable_v<s>);
}

TYPED_TEST(linear_structure, erase_removes_one_value_with_the_key_and_an_equal_value) {
  typename TestFixture::tagged_t s;
  for (int i = 0; i < 300; ++i) s.insert({i, Eigen::Vector3d(i % 100, 0, 0)});  // three ids per key
  EXPECT_FALSE(s.erase({7, Eigen::Vector3d(8, 0, 0)})) << "same key as id 8, other value";
  EXPECT_FALSE(s.erase({1000, Eigen::Vector3d(7, 0, 0)})) << "same value as nothing stored";
  ASSERT_TRUE(s.erase({107, Eigen::Vector3d(7, 0, 0)}));
  EXPECT_FALSE(s.erase({107, Eigen::Vector3d(7, 0, 0)})) << "erased once, gone";
  EXPECT_EQ(s.size(), 299u);
  std::vector<cknn::neighbor<tagged, double>> out;
  s.within(Eigen::Vector3d(7, 0, 0), 0, out);
  std::vector<int> at_seven;
  for (const auto& n : out) at_seven.push_back(n.value.id);
  std::sort(at_seven.begin(), at_seven.end());
  EXPECT_EQ(at_seven, (std::vector<int>{7, 207}));
  s.nearest(Eigen::Vector3d(7, 0, 0), 300, out);
  EXPECT_EQ(out.size(), 299u);
  EXPECT_TRUE(
      std::none_of(out.begin(), out.end(), [](const auto& n) { return n.value.id == 107; }));
  EXPECT_EQ(TestFixture::ids(s).size(), 299u);
}

TYPED_TEST(linear_structure, erase_without_equality_takes_any_value_with_the_key) {
  typename TestFixture::point_t s;
  for (int i = 0; i < 3; ++i) s.insert(Eigen::Vector3d(1, 2, 3));
  s.insert(Eigen::Vector3d(0, 0, 0));
  EXPECT_FALSE(s.erase(Eigen::Vector3d(1, 2, 3.5)));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(s.erase(Eigen::Vector3d(1, 2, 3))) << i;
  EXPECT_FALSE(s.erase(Eigen::Vector3d(1, 2, 3)));
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s.nearest(Eigen::Vector3d(1, 2, 3))->value, Eigen::Vector3d(0, 0, 0));
  EXPECT_THROW(s.erase(Eigen::Vector3d(std::nan(""), 0, 0)), std::invalid_argument);
  EXPECT_EQ(s.size(), 1u);
  ASSERT_TRUE(s.erase(Eigen::Vector3d(0, 0, 0)));
  EXPECT_TRUE(s.empty());
  EXPECT_FALSE(s.nearest(Eigen::Vector3d(1, 2, 3)));
}

TYPED_TEST(linear_structure, erase_matches_a_kd_tree_given_the_same_operations) {
  using key = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
  const cknn::se3<> space = paper_se3();
  cknn::linear<key, cknn::se3<>, std::identity, TypeParam> s{space};
  cknn::kd_tree<key, cknn::se3<>, std::identity, cknn::single_thread> tree{space};
  std::vector<key> stored;
  rng_t rng(21);
  std::vector<cknn::neighbor<key, double>> got, want;
  for (int step = 0; step < 3000; ++step) {
    if (rng() % 3 || stored.empty()) {
      stored.push_back(
          gen<cknn::se3<>>::key(space, rng, step % 2 ? shape::duplicates : shape::uniform));
      s.insert(stored.back()), tree.insert(stored.back());
    } else {
      const std::size_t i = rng() % stored.size();
      ASSERT_EQ(s.erase(stored[i]), tree.erase(stored[i])) << "step " << step;
      stored[i] = stored.back();
      stored.pop_back();
    }
    ASSERT_EQ(s.size(), tree.size());
    if (step % 50 == 0) {
      const key q = gen<cknn::se3<>>::key(space, rng, shape::uniform);
      s.nearest(q, 12, got);
      tree.nearest(q, 12, want);
      ASSERT_TRUE(same_results(space, q, got, want)) << "step " << step;
    }
  }
}

TYPED_TEST(linear_structure, move_construction_and_assignment_take_the_values) {
  typename TestFixture::tagged_t a;
  for (int i = 0; i < 1000; ++i) a.insert({i, Eigen::Vector3d(i, 1, 0)});  // several chunks
  ASSERT_TRUE(a.erase({5, Eigen::Vector3d(5, 1, 0)}));
  typename TestFixture::tagged_t b(std::move(a));
  EXPECT_EQ(b.size(), 999u);
  EXPECT_EQ(TestFixture::ids(b).size(), 999u);
  EXPECT_EQ(b.nearest(Eigen::Vector3d(5, 1, 0))->distance, 1.0) << "the erase moved along";
  EXPECT_TRUE(a.empty());
  EXPECT_TRUE(TestFixture::ids(a).empty());
  EXPECT_FALSE(a.nearest(Eigen::Vector3d(5, 1, 0)));
  a.insert({-1, Eigen::Vector3d(0, 0, 0)});  // the moved-from structure is usable
  EXPECT_EQ(TestFixture::ids(a), std::vector<int>{-1});

  typename TestFixture::tagged_t c;
  for (int i = 0; i < 10; ++i) c.insert({2000 + i, Eigen::Vector3d(0, 0, i)});
  c = std::move(b);
  EXPECT_EQ(c.size(), 999u);
  EXPECT_EQ(TestFixture::ids(c).front(), 0);
  EXPECT_EQ(TestFixture::ids(c).back(), 999);
  EXPECT_TRUE(b.empty());
  auto& self = c;
  c = std::move(self);
  EXPECT_EQ(c.size(), 999u) << "self-move keeps the values";
  c.clear();
  EXPECT_TRUE(c.empty());
  EXPECT_FALSE(c.nearest(Eigen::Vector3d(5, 1, 0)));
}

/// Values that count their live copies, to see that moves neither leak nor destroy twice.
struct counted {
  static inline int live = 0;
  int id;
  Eigen::Vector3d p;
  counted(int i, Eigen::Vector3d q) : id(i), p(q) { ++live; }
  counted(const counted& o) : id(o.id), p(o.p) { ++live; }
  counted& operator=(const counted&) = default;
  ~counted() { --live; }
  bool operator==(const counted& o) const { return id == o.id; }
};
struct key_of_counted {
  const Eigen::Vector3d& operator()(const counted& c) const { return c.p; }
};

TYPED_TEST(linear_structure, moves_and_erases_destroy_every_value_once) {
  ASSERT_EQ(counted::live, 0);
  {
    using s_t = cknn::linear<counted, cknn::l2<3>, key_of_counted, TypeParam>;
    s_t a;
    for (int i = 0; i < 500; ++i) a.insert(counted{i, Eigen::Vector3d(i, 0, 0)});
    for (int i = 0; i < 500; i += 2) ASSERT_TRUE(a.erase(counted{i, Eigen::Vector3d(i, 0, 0)}));
    s_t b(std::move(a));
    s_t c;
    for (int i = 0; i < 100; ++i) c.insert(counted{i, Eigen::Vector3d(0, i, 0)});
    c = std::move(b);
    EXPECT_EQ(c.size(), 250u);
  }
  EXPECT_EQ(counted::live, 0) << "values leaked or destroyed twice";
}

// ---- erase beside concurrent inserts and queries -----------------------------------------------

template <class Policy>
class linear_concurrent : public ::testing::Test {};
using thread_safe_policies = ::testing::Types<cknn::concurrent, cknn::locked>;
TYPED_TEST_SUITE(linear_concurrent, thread_safe_policies);

TYPED_TEST(linear_concurrent, erasers_inserters_and_readers_agree_at_the_end) {
  constexpr int threads = 4;
  constexpr int per_thread = 1500;
  cknn::linear<tagged, cknn::l2<3>, key_of_tagged, TypeParam> s;
  std::atomic<int> wrong{0};
  std::latch start(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      rng_t rng(static_cast<std::uint64_t>(t) + 30);
      std::vector<cknn::neighbor<tagged, double>> out;
      start.arrive_and_wait();
      for (int i = 0; i < per_thread; ++i) {
        // Every thread uses the same few keys, so that erasers race for equal-key slots and only
        // the id tells the values apart.
        const tagged v{t * per_thread + i,
                       gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::duplicates)};
        s.insert(v);
        if (i % 2) {
          if (!s.erase(v)) wrong.fetch_add(1, std::memory_order_relaxed);
          s.within(v.p, 0, out);
          if (std::any_of(out.begin(), out.end(),
                          [&](const auto& n) { return n.value.id == v.id; }))
            wrong.fetch_add(1, std::memory_order_relaxed);
        }
      }
    });
  }
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0);
  std::vector<int> ids;
  s.for_each([&](const tagged& v) { ids.push_back(v.id); });
  std::sort(ids.begin(), ids.end());
  std::vector<int> want;
  for (int i = 0; i < threads * per_thread; i += 2) want.push_back(i);
  EXPECT_EQ(ids, want);
  EXPECT_EQ(s.size(), want.size());
}

TYPED_TEST(linear_concurrent, racing_erases_of_one_copy_let_exactly_one_win) {
  // Each round stores one more copy of x, then releases two spinning threads at once to erase x:
  // they often find the same slot, and exactly one may win it.
  constexpr int rounds = 5000;
  cknn::linear<tagged, cknn::l2<3>, key_of_tagged, TypeParam> s;
  const tagged x{1, Eigen::Vector3d(0.5, 0.5, 0.5)};
  s.insert({2, x.p});                   // same key, other value: never erased
  std::atomic<int> go{0}, finished{0};  // round released / erases finished, counted up
  std::atomic<int> wins{0};
  int bad_rounds = 0;
  auto eraser = [&] {
    for (int r = 1; r <= rounds; ++r) {
      while (go.load(std::memory_order_acquire) < r) std::this_thread::yield();
      if (s.erase(x)) wins.fetch_add(1, std::memory_order_relaxed);
      finished.fetch_add(1, std::memory_order_release);
    }
  };
  std::thread a(eraser), b(eraser);
  for (int r = 1; r <= rounds; ++r) {
    s.insert(x);
    go.store(r, std::memory_order_release);
    while (finished.load(std::memory_order_acquire) < 2 * r) std::this_thread::yield();
    if (wins.exchange(0, std::memory_order_relaxed) != 1) ++bad_rounds;
  }
  a.join(), b.join();
  EXPECT_EQ(bad_rounds, 0) << "rounds where not exactly one erase of the single copy succeeded";
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s.nearest(x.p)->value.id, 2);
}

}  // namespace
