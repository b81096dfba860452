// SPDX-License-Identifier: BSD-3-Clause
// cknn::save / cknn::load: a saved tree loads back with the same values and answers, under every
// policy and for R^3, SO(3) and weighted SE(3) poses; every truncation, every corrupted
// byte, a foreign stream, another format version, another space and an invalid saved key throw
// cknn::format_error (never undefined behaviour: this test also runs under the sanitizers).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <cknn/cknn.hpp>
#include <cknn/inspect.hpp>
#include <cknn/serialize.hpp>

namespace {

using key3 = Eigen::Vector3d;

template <class Tree>
std::vector<typename Tree::value_type> values_of(const Tree& t) {
  std::vector<typename Tree::value_type> v;
  t.for_each([&](const auto& x) { v.push_back(x); });
  return v;
}

std::vector<key3> random_points(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<key3> v(n);
  for (auto& p : v) p = key3(u(rng), u(rng), u(rng));
  return v;
}

bool same_points(std::vector<key3> a, std::vector<key3> b) {
  auto less = [](const key3& x, const key3& y) {
    return std::lexicographical_compare(x.data(), x.data() + 3, y.data(), y.data() + 3);
  };
  std::sort(a.begin(), a.end(), less);
  std::sort(b.begin(), b.end(), less);
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(),
                                            [](const key3& x, const key3& y) { return x == y; });
}

template <class Policy>
class serialize : public ::testing::Test {};
using policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(serialize, policies);

TYPED_TEST(serialize, round_trip_keeps_values_and_answers) {
  using tree_t = cknn::kd_tree<key3, cknn::l2<3>, std::identity, TypeParam, 8>;
  for (std::size_t n : {0u, 1u, 7u, 1000u}) {
    tree_t tree;
    const auto pts = random_points(n, static_cast<unsigned>(n));
    for (const auto& p : pts) tree.insert(p);
    if (n > 3) {
      ASSERT_TRUE(tree.erase(pts[3]));  // erased values are not saved
    }
    std::stringstream s;
    cknn::save(tree, s);
    const tree_t back = cknn::load<tree_t>(s);
    EXPECT_EQ(back.size(), tree.size());
    EXPECT_TRUE(same_points(values_of(back), values_of(tree)));
    EXPECT_NO_THROW(cknn::verify(back));
    for (const auto& q : random_points(50, 99)) {
      const auto a = tree.nearest(q), b = back.nearest(q);
      ASSERT_EQ(a.has_value(), b.has_value());
      if (a) {
        EXPECT_EQ(a->distance, b->distance);
      }
    }
  }
}

TEST(serialize, so3_and_weighted_se3_poses) {
  using pose = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
  using tree_t = cknn::kd_tree<pose, cknn::se3<>>;
  tree_t tree{cknn::se3<>{1.0, 100.0}};
  for (int i = 0; i < 300; ++i) tree.insert(pose{key3::Random(), Eigen::Quaterniond::UnitRandom()});
  std::stringstream s;
  cknn::save(tree, s);
  const tree_t back = cknn::load<tree_t>(s, cknn::se3<>{1.0, 100.0});
  EXPECT_EQ(back.size(), 300u);
  const auto q = std::make_tuple(key3(0.1, 0.2, 0.3), Eigen::Quaterniond::Identity());
  EXPECT_EQ(back.nearest(q)->distance, tree.nearest(q)->distance);

  using so3_tree = cknn::kd_tree<Eigen::Quaterniond, cknn::so3<>>;
  so3_tree rotations;
  for (int i = 0; i < 100; ++i) rotations.insert(Eigen::Quaterniond::UnitRandom());
  std::stringstream r;
  cknn::save(rotations, r);
  EXPECT_EQ(cknn::load<so3_tree>(r).size(), 100u);
}

using small_tree = cknn::kd_tree<key3, cknn::l2<3>>;

std::string saved_bytes(std::size_t n) {
  small_tree t;
  for (const auto& p : random_points(n, 3)) t.insert(p);
  std::stringstream s;
  cknn::save(t, s);
  return s.str();
}

template <class Tree = small_tree>
std::string load_error(const std::string& bytes) {
  std::istringstream in(bytes);
  try {
    (void)cknn::load<Tree>(in);
  } catch (const cknn::format_error& e) {
    return e.what();
  }
  return "";
}

TEST(serialize, every_truncation_and_every_corrupted_byte_is_refused) {
  const std::string good = saved_bytes(20);
  for (std::size_t len = 0; len < good.size(); ++len)
    EXPECT_NE(load_error(good.substr(0, len)), "") << "truncated to " << len << " bytes";
  for (std::size_t i = 0; i < good.size(); ++i) {
    std::string bad = good;
    bad[i] = static_cast<char>(bad[i] ^ 0x5a);
    EXPECT_NE(load_error(bad), "") << "byte " << i << " corrupted";
  }
}

TEST(serialize, foreign_streams_are_named) {
  const std::string good = saved_bytes(5);
  EXPECT_NE(load_error("PK\x03\x04 not a tree at all").find("not a saved cknn tree"),
            std::string::npos);
  std::string v2 = good;
  v2[8] = 2;  // the version word follows the 8-byte magic
  EXPECT_NE(load_error(v2).find("format version 2"), std::string::npos);
  using other_space = cknn::kd_tree<key3, cknn::l1<3>>;
  EXPECT_NE(load_error<other_space>(good).find("another space"), std::string::npos)
      << load_error<other_space>(good);
  using other_size = cknn::kd_tree<Eigen::Vector4d, cknn::l2<4>>;
  EXPECT_NE(load_error<other_size>(good).find("bytes"), std::string::npos);
}

TEST(serialize, a_saved_key_the_space_rejects_is_refused) {
  // A stream that is well formed but holds a non-finite key: rewritten with a fresh checksum.
  std::string bytes = saved_bytes(3);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t values_at = bytes.size() - 8 - 3 * sizeof(key3);
  std::memcpy(bytes.data() + values_at, &nan, sizeof nan);
  cknn::detail::serial::checksum sum;
  sum.add(bytes.data(), bytes.size() - 8);
  const std::uint64_t h = sum.value();
  std::memcpy(bytes.data() + bytes.size() - 8, &h, sizeof h);
  EXPECT_NE(load_error(bytes).find("invalid for the space"), std::string::npos)
      << load_error(bytes);
}

}  // namespace
