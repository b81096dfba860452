// SPDX-License-Identifier: BSD-3-Clause
// Bad input gets std::invalid_argument naming the problem, and leaves the structure unchanged:
// non-finite keys, non-unit quaternions, wrong dynamic sizes, bad radii, bad weights; k == 0
// returns nothing.
#include "test_support.hpp"

#include <limits>

namespace {

using namespace cknn_test;
using se3_key = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
constexpr double nan = std::numeric_limits<double>::quiet_NaN();
constexpr double inf = std::numeric_limits<double>::infinity();

/// Expects f() to throw std::invalid_argument whose message contains `needle`.
template <class F>
void expect_invalid(F&& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

/// The sorted distances of every stored value to a probe: the tree's content, as seen from outside.
template <class Tree, class Key>
std::vector<double> fingerprint(const Tree& t, const Key& probe) {
  std::vector<cknn::neighbor<Key, double>> out;
  t.within(probe, inf, out);
  std::vector<double> d;
  for (const auto& n : out) d.push_back(n.distance);
  return d;
}

template <class Policy>
class bad_input : public ::testing::Test {};
using policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(bad_input, policies);

TYPED_TEST(bad_input, rejects_non_finite_and_non_unit_keys_and_leaves_tree_unchanged) {
  cknn::kd_tree<se3_key, cknn::se3<>, std::identity, TypeParam> tree{paper_se3()};
  rng_t rng(1);
  for (int i = 0; i < 200; ++i)
    tree.insert(gen<cknn::se3<>>::key(tree.space(), rng, shape::uniform));
  const se3_key probe{Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Quaterniond::Identity()};
  const auto before = fingerprint(tree, probe);
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  expect_invalid([&] { tree.insert({Eigen::Vector3d(nan, 0, 0), id}); }, "not finite");
  expect_invalid([&] { tree.insert({Eigen::Vector3d(0, inf, 0), id}); }, "coordinate 1");
  expect_invalid(
      [&] {
        tree.insert({Eigen::Vector3d(0, 0, 0), Eigen::Quaterniond(1, 0, 0, 0.01)});
      },
      "norm");
  expect_invalid(
      [&] {
        tree.insert({Eigen::Vector3d(0, 0, 0), Eigen::Quaterniond(0, 0, 0, 0)});
      },
      "norm");
  expect_invalid(
      [&] {
        tree.insert({Eigen::Vector3d(0, 0, 0), Eigen::Quaterniond(nan, 0, 0, 1)});
      },
      "component 3");
  expect_invalid([&] { (void)tree.nearest({Eigen::Vector3d(nan, 0, 0), id}); }, "not finite");
  expect_invalid([&] { (void)tree.erase({Eigen::Vector3d(nan, 0, 0), id}); }, "not finite");
  std::vector<cknn::neighbor<se3_key, double>> out;
  expect_invalid([&] { tree.within(probe, -1.0, out); }, "radius");
  expect_invalid([&] { tree.within(probe, nan, out); }, "radius");
  expect_invalid([&] { tree.nearest(probe, 3, -0.5, out); }, "radius");
  EXPECT_EQ(tree.size(), 200u);
  EXPECT_EQ(fingerprint(tree, probe), before);
  EXPECT_NO_THROW(cknn::verify(tree));
  // Within the tolerance: accepted and normalised.
  EXPECT_NO_THROW(tree.insert({Eigen::Vector3d(0, 0, 0), Eigen::Quaterniond(1 + 1e-8, 0, 0, 0)}));
  EXPECT_EQ(tree.nearest({Eigen::Vector3d(0, 0, 0), id})->distance, 0.0);
}

TYPED_TEST(bad_input, k_zero_returns_nothing_and_infinite_radius_returns_everything) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>, std::identity, TypeParam> tree;
  for (int i = 0; i < 50; ++i) tree.insert(Eigen::Vector3d(i, 0, 0));
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> out(5);
  tree.nearest(Eigen::Vector3d::Zero(), 0, out);
  EXPECT_TRUE(out.empty());
  tree.nearest(Eigen::Vector3d::Zero(), 0, 1.0, out);
  EXPECT_TRUE(out.empty());
  tree.within(Eigen::Vector3d::Zero(), inf, out);
  EXPECT_EQ(out.size(), 50u);
}

TEST(bad_input_spaces, wrong_dynamic_size_is_named) {
  cknn::kd_tree<Eigen::VectorXd, cknn::l2<Eigen::Dynamic>> tree{cknn::l2<Eigen::Dynamic>{4}};
  expect_invalid([&] { tree.insert(Eigen::VectorXd::Zero(3)); }, "3 coordinates, the space has 4");
  EXPECT_TRUE(tree.empty());
  expect_invalid([] { cknn::l2<Eigen::Dynamic>{0}; }, "dimension");
}

TEST(bad_input_spaces, weights_must_be_positive_and_finite) {
  expect_invalid([] { cknn::se3<> s{1.0, 0.0}; }, "weight 1");
  expect_invalid([] { cknn::se3<> s{-1.0, 1.0}; }, "weight 0");
  expect_invalid([] { cknn::se3<> s{1.0, nan}; }, "weight 1");
  expect_invalid([] { cknn::se2<> s{inf, 1.0}; }, "weight 0");
}

TEST(bad_input_spaces, exponents_below_one_and_bad_periods_are_refused) {
  expect_invalid([] { cknn::lp_norm<3> s{0.5}; }, "exponent p is 0.5");
  expect_invalid([] { cknn::lp_norm<3> s{nan}; }, "exponent p");
  expect_invalid([] { cknn::lp_norm<Eigen::Dynamic> s(0, 2.0); }, "dimension");
  expect_invalid([] { cknn::torus<2> s{Eigen::Vector2d{1, 0}}; }, "period 1 is 0");
  expect_invalid([] { cknn::torus<2> s{Eigen::Vector2d{inf, 1}}; }, "period 0");
  expect_invalid([] { cknn::torus<2> s(Eigen::Vector2d{1, 1}, 0.9); }, "exponent p");
  cknn::kd_tree<Eigen::VectorXd, cknn::torus<Eigen::Dynamic>> tree{
      cknn::torus<Eigen::Dynamic>{Eigen::VectorXd::Ones(3)}};
  expect_invalid([&] { tree.insert(Eigen::VectorXd::Zero(2)); }, "2 coordinates, the space has 3");
  expect_invalid([&] { tree.insert(Eigen::Vector3d{0, nan, 0}); }, "coordinate 1");
  EXPECT_TRUE(tree.empty());
}

TEST(bad_input_spaces, so2_rejects_non_finite_angles) {
  cknn::kd_tree<double, cknn::so2<>> tree;
  expect_invalid([&] { tree.insert(nan); }, "angle");
  expect_invalid([&] { tree.insert(-inf); }, "angle");
  EXPECT_TRUE(tree.empty());
}

TEST(bad_input_spaces, linear_validates_like_the_tree) {
  cknn::linear<Eigen::Vector3d, cknn::l2<3>> oracle;
  expect_invalid([&] { oracle.insert(Eigen::Vector3d(0, nan, 0)); }, "not finite");
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> out;
  expect_invalid([&] { oracle.within(Eigen::Vector3d::Zero(), -2.0, out); }, "radius");
  EXPECT_TRUE(oracle.empty());
}

}  // namespace
