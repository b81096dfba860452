// SPDX-License-Identifier: BSD-3-Clause
// Linearizability of real concurrent histories under the concurrent policy: 2, 4 and 8 threads
// insert, erase and query (nearest, within) one kd_tree on R^3 with keys from a 12-point grid,
// every operation stamped from one seq_cst counter before it begins and after it returns. Each
// value has a unique id. Afterwards every query is checked against the values that were possibly
// present (insert began before the query ended, no erase completed before it began) and certainly
// present (insert completed before the query began, no erase began before it ended): every value
// returned is possibly present, at its exact distance, at most once; nearest returns a distance
// <= that of every certainly present value (and nothing only when none is); within returns every
// certainly present value within the radius. CKNN_STRESS_SCALE (default 1) scales the op counts.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <latch>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

namespace {

using cknn_test::stored_distance;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

struct value {
  Eigen::Vector3d key;
  std::uint32_t id;
  bool operator==(const value& o) const { return id == o.id; }
};
struct key_of_value {
  const Eigen::Vector3d& operator()(const value& v) const { return v.key; }
};

constexpr std::uint64_t never = std::numeric_limits<std::uint64_t>::max();

/// One value's history: the stamps around its insert and (if any) its erase.
struct life {
  value v;
  std::uint64_t insert_begin = never, insert_end = never, erase_begin = never, erase_end = never;
};

/// One query: its stamps, what it asked, what it got (ids and distances).
struct query {
  std::uint64_t begin, end;
  bool nearest;  // else within
  Eigen::Vector3d q;
  double radius;
  std::vector<std::pair<std::uint32_t, double>> got;
};

Eigen::Vector3d grid_key(std::mt19937_64& rng) {
  std::uniform_int_distribution<int> x(0, 2), yz(0, 1);
  return Eigen::Vector3d(x(rng), yz(rng), yz(rng));
}

template <std::size_t LeafSize>
void run_history(int threads) {
  const double scale = env_or("CKNN_STRESS_SCALE", 1);
  const auto ops = static_cast<std::size_t>(80000 * scale / threads) + 200;
  const cknn::l2<3> space;
  cknn::kd_tree<value, cknn::l2<3>, key_of_value, cknn::concurrent, LeafSize> tree{space};
  std::atomic<std::uint64_t> clock{0};
  auto stamp = [&] { return clock.fetch_add(1, std::memory_order_seq_cst); };
  std::vector<std::vector<life>> lives(static_cast<std::size_t>(threads));
  std::vector<std::vector<query>> queries(static_cast<std::size_t>(threads));
  std::atomic<std::size_t> failed_erases{0};
  std::latch start(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      std::mt19937_64 rng(static_cast<std::uint64_t>(t) * 7919 + 17);
      std::vector<life>& mine = lives[static_cast<std::size_t>(t)];
      std::vector<query>& asked = queries[static_cast<std::size_t>(t)];
      mine.reserve(ops);
      std::size_t oldest_live = 0;  // my values before it are erased
      std::vector<cknn::neighbor<value, double>> out;
      static constexpr double radii[] = {0, 1, 1.5, 2, 2.5};
      start.arrive_and_wait();
      for (std::size_t i = 0; i < ops; ++i) {
        const unsigned dice = static_cast<unsigned>(rng() % 100);
        const std::size_t live = mine.size() - oldest_live;
        if (dice < 35 && live < 16) {
          life& l = mine.emplace_back();
          l.v = value{grid_key(rng), static_cast<std::uint32_t>(t) << 24 |
                                         static_cast<std::uint32_t>(mine.size() - 1)};
          l.insert_begin = stamp();
          tree.insert(l.v);
          l.insert_end = stamp();
        } else if (dice < 65 && live > 0) {
          // The oldest, or (one time in three) a random live one of mine.
          std::size_t j = oldest_live;
          if (rng() % 3 == 0) j += rng() % live;
          std::swap(mine[j], mine[oldest_live]);  // keep erased ones at the front
          life& l = mine[oldest_live++];
          l.erase_begin = stamp();
          const bool erased = tree.erase(l.v);
          l.erase_end = stamp();
          if (!erased) failed_erases.fetch_add(1);
        } else {
          query& q = asked.emplace_back();
          q.nearest = rng() % 2 == 0;
          q.q = rng() % 2 ? grid_key(rng) : Eigen::Vector3d(grid_key(rng).array() + 0.25);
          q.radius = radii[rng() % 5];
          q.begin = stamp();
          if (q.nearest) {
            if (auto n = tree.nearest(q.q)) q.got.emplace_back(n->value.id, n->distance);
          } else {
            tree.within(q.q, q.radius, out);
            for (const auto& n : out) q.got.emplace_back(n.value.id, n.distance);
          }
          q.end = stamp();
        }
      }
    });
  for (auto& t : pool) t.join();
  EXPECT_EQ(failed_erases.load(), 0u) << "an erase of a present value (erased by no one else)";

  // Every value by id, sorted by insert_begin.
  std::vector<const life*> all;
  for (const auto& m : lives)
    for (const life& l : m) all.push_back(&l);
  std::sort(all.begin(), all.end(),
            [](const life* a, const life* b) { return a->insert_begin < b->insert_begin; });
  std::unordered_map<std::uint32_t, const life*> by_id;
  for (const life* l : all) by_id.emplace(l->v.id, l);

  std::size_t checked = 0, wrong = 0;
  std::ostringstream first;
  auto report = [&](const query& q, const std::string& what) {
    if (wrong++ < 5)
      first << (q.nearest ? "nearest" : "within") << " at (" << q.q.transpose() << ") r "
            << q.radius << " [" << q.begin << ", " << q.end << "]: " << what << "\n";
  };
  for (const auto& qs : queries)
    for (const query& q : qs) {
      ++checked;
      std::vector<std::uint32_t> seen;
      for (const auto& [id, d] : q.got) {
        const auto it = by_id.find(id);
        if (it == by_id.end()) {
          report(q, "unknown id");
          continue;
        }
        const life& l = *it->second;
        if (!(l.insert_begin < q.end)) report(q, "returns a value inserted after it ended");
        if (l.erase_end < q.begin) report(q, "returns a value erased before it began");
        if (stored_distance(space, q.q, l.v.key) != d) report(q, "wrong distance");
        if (!q.nearest && d > q.radius) report(q, "beyond the radius");
        seen.push_back(id);
      }
      std::sort(seen.begin(), seen.end());
      if (std::adjacent_find(seen.begin(), seen.end()) != seen.end())
        report(q, "a value returned twice");
      // The certainly present values.
      double closest_certain = std::numeric_limits<double>::infinity();
      for (const life* l : all) {
        if (l->insert_begin >= q.begin) break;  // sorted: no later value is certain
        if (!(l->insert_end < q.begin) || l->erase_begin < q.end) continue;
        const double d = stored_distance(space, q.q, l->v.key);
        closest_certain = std::min(closest_certain, d);
        if (!q.nearest && d <= q.radius && !std::binary_search(seen.begin(), seen.end(), l->v.id))
          report(q, "misses a certainly present value within the radius");
      }
      if (q.nearest) {
        if (q.got.empty() && closest_certain < std::numeric_limits<double>::infinity())
          report(q, "nothing returned although a value was certainly present");
        if (!q.got.empty() && q.got[0].second > closest_certain)
          report(q, "a certainly present value is nearer than the answer");
      }
    }
  EXPECT_EQ(wrong, 0u) << wrong << " violations in " << checked << " queries; first:\n"
                       << first.str();
  EXPECT_GT(checked, 0u);
  cknn::verify(tree);
  std::size_t live = 0;
  for (const life* l : all) live += l->erase_end == never;
  EXPECT_EQ(tree.size(), live);
  std::printf("%d threads: %zu values, %zu queries checked\n", threads, all.size(), checked);
}

TEST(linearizability, threads_2) { run_history<4>(2); }
TEST(linearizability, threads_4) { run_history<4>(4); }
TEST(linearizability, threads_8) { run_history<4>(8); }
TEST(linearizability, threads_8_default_leaf) { run_history<cknn::default_leaf_size>(8); }

}  // namespace
