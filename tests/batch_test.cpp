// SPDX-License-Identifier: BSD-3-Clause
// Batch queries against brute force on every space: k-nearest (with fill), k-nearest within a
// radius, radius queries into offsets + values, on 1 and 3 threads, and beside concurrent inserts.
#include "test_support.hpp"

#include <atomic>
#include <ranges>
#include <stdexcept>
#include <thread>

namespace {

using namespace cknn_test;

template <class Space>
class batch : public ::testing::Test {};
using spaces = ::testing::Types<cknn::l2<3>, cknn::linf<3>, cknn::l2<Eigen::Dynamic>, cknn::so2<>,
                                cknn::so3<>, cknn::se2<>, cknn::se3<>, cknn::se3<float>>;
TYPED_TEST_SUITE(batch, spaces);

TYPED_TEST(batch, every_form_equals_brute_force_on_any_thread_count) {
  using space = TypeParam;
  using key = typename space::key_type;
  using neighbor = cknn::neighbor<key, typename space::scalar>;
  const space s = gen<space>::make();
  for (shape sh : {shape::uniform, shape::clustered, shape::duplicates}) {
    SCOPED_TRACE(name(sh));
    rng_t rng(3);
    cknn::kd_tree<key, space> tree{s};
    cknn::linear<key, space, std::identity, cknn::single_thread> oracle{s};
    std::vector<key> keys(3000), queries(500);
    for (auto& k : keys) k = gen<space>::key(s, rng, sh), oracle.insert(k);
    for (auto& q : queries) q = gen<space>::key(s, rng, sh);
    tree.insert(keys);
    const neighbor fill{key{}, std::numeric_limits<typename space::scalar>::infinity()};
    std::vector<neighbor> want;
    for (std::size_t threads : {1, 3}) {
      // k = 20 within the 10th distance of query 0: rows shorter than k get the fill value
      oracle.nearest(queries[0], 10, want);
      const double r = static_cast<double>(want.back().distance);
      for (double radius : {std::numeric_limits<double>::infinity(), r}) {
        std::vector<neighbor> out(queries.size() * 20);
        cknn::batch_nearest(tree, queries, 20, std::span(out), fill,
                            {.threads = threads, .radius = radius});
        for (std::size_t i = 0; i < queries.size(); ++i) {
          oracle.nearest(queries[i], 20, static_cast<typename space::scalar>(radius), want);
          std::vector<neighbor> row(
              out.begin() + static_cast<std::ptrdiff_t>(i * 20),
              out.begin() + static_cast<std::ptrdiff_t>(i * 20 + want.size()));
          ASSERT_TRUE(same_results(s, queries[i], row, want)) << "query " << i;
          for (std::size_t j = want.size(); j < 20; ++j)
            ASSERT_EQ(out[i * 20 + j].distance, fill.distance);
        }
      }
      std::vector<std::size_t> offsets{42};
      std::vector<neighbor> values;
      cknn::batch_within(tree, queries, static_cast<typename space::scalar>(r), offsets, values,
                         threads);
      ASSERT_EQ(offsets.size(), queries.size() + 1);
      ASSERT_EQ(offsets.back(), values.size());
      for (std::size_t i = 0; i < queries.size(); ++i) {
        oracle.within(queries[i], static_cast<typename space::scalar>(r), want);
        std::vector<neighbor> row(values.begin() + static_cast<std::ptrdiff_t>(offsets[i]),
                                  values.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]));
        ASSERT_TRUE(same_results(s, queries[i], row, want)) << "within, query " << i;
      }
    }
  }
}

TEST(batch_checks, bad_input_throws_before_any_output_changes) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  tree.insert(Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> queries(100, Eigen::Vector3d::Ones());
  const cknn::neighbor<Eigen::Vector3d, double> fill{Eigen::Vector3d::Zero(), -1};
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> out(200, fill);
  EXPECT_THROW(cknn::batch_nearest(tree, queries, 3, std::span(out), fill),
               std::invalid_argument);  // size
  EXPECT_THROW(cknn::batch_nearest(tree, queries, 2, std::span(out), fill, {.radius = -1}),
               std::invalid_argument);
  EXPECT_THROW(cknn::batch_nearest(tree, queries, 2, std::span(out), fill, {.eps = -0.5}),
               std::invalid_argument);
  queries[77].x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(cknn::batch_nearest(tree, queries, 2, std::span(out), fill, {.threads = 2}),
               std::invalid_argument);
  std::vector<std::size_t> offsets{1, 2};
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> values;
  EXPECT_THROW(cknn::batch_within(tree, queries, 1.0, offsets, values), std::invalid_argument);
  for (const auto& n : out) ASSERT_EQ(n.distance, -1);
  EXPECT_EQ(offsets, (std::vector<std::size_t>{1, 2}));
}

TEST(batch_checks, a_sink_sees_each_query_once_with_the_rows_of_the_array_form) {
  using key = Eigen::Vector3d;
  using neighbor = cknn::neighbor<key, double>;
  cknn::kd_tree<key, cknn::l2<3>> tree;
  rng_t rng(9);
  std::vector<key> keys(3000);
  for (auto& k : keys) k = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::clustered);
  tree.insert(keys);
  // Keys made on the fly from an index, as a caller holding rows of numbers would pass them.
  const auto queries = std::views::iota(std::size_t{0}, std::size_t{700}) |
                       std::views::transform([&](std::size_t i) {
                         return keys[(i * 37) % keys.size()] + key::Constant(0.01);
                       });
  const neighbor fill{key::Zero(), -1};
  std::vector<neighbor> out(700 * 5);
  cknn::batch_nearest(tree, queries, 5, std::span(out), fill, {.threads = 1});
  for (std::size_t threads : {1, 3}) {
    std::vector<std::atomic<int>> calls(700);
    std::vector<neighbor> seen(700 * 5, fill);
    cknn::batch_nearest(tree, queries, 5,
                        [&](std::size_t i, std::span<const neighbor> row) {
                          calls[i].fetch_add(1, std::memory_order_relaxed);
                          std::copy(row.begin(), row.end(),
                                    seen.begin() + static_cast<std::ptrdiff_t>(i * 5));
                        },
                        {.threads = threads});
    for (std::size_t i = 0; i < 700; ++i) {
      ASSERT_EQ(calls[i].load(), 1) << "query " << i;
      for (std::size_t j = 0; j < 5; ++j)
        ASSERT_EQ(seen[i * 5 + j].distance, out[i * 5 + j].distance) << i << ", " << j;
    }
  }
  // An invalid key throws before the sink is first called; what the sink throws reaches the caller.
  std::vector<key> bad(300, key::Ones());
  bad[211].y() = std::numeric_limits<double>::quiet_NaN();
  std::atomic<int> calls{0};
  EXPECT_THROW(
      cknn::batch_nearest(tree, bad, 2, [&](std::size_t, std::span<const neighbor>) { ++calls; },
                          {.threads = 2}),
      std::invalid_argument);
  EXPECT_EQ(calls.load(), 0);
  EXPECT_THROW(cknn::batch_nearest(tree, keys, 2,
                                   [](std::size_t i, std::span<const neighbor>) {
                                     if (i == 1234) throw std::runtime_error("sink");
                                   },
                                   {.threads = 2}),
               std::runtime_error);
}

TEST(batch_checks, batches_beside_concurrent_inserts_find_every_earlier_value) {
  using key = Eigen::Vector3d;
  cknn::kd_tree<key, cknn::l2<3>> tree;
  rng_t rng(5);
  std::vector<key> early(2000), late(20000);
  for (auto& k : early) k = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform);
  for (auto& k : late) k = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform);
  tree.insert(early);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (const auto& k : late) tree.insert(k);
    done.store(true);
  });
  const cknn::neighbor<key, double> fill{key::Zero(), -1};
  std::vector<cknn::neighbor<key, double>> out(early.size());
  do {
    cknn::batch_nearest(tree, early, 1, std::span(out), fill, {.threads = 2});
    for (const auto& n : out) ASSERT_EQ(n.distance, 0.0);  // each early key finds itself
  } while (!done.load());
  writer.join();
  EXPECT_EQ(tree.size(), early.size() + late.size());
}

}  // namespace
