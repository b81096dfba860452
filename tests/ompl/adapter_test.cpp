// SPDX-License-Identifier: BSD-3-Clause
// cknn/ompl.hpp against OMPL's brute-force NearestNeighborsLinear, on SE(3) and R^3: results equal
// in distance element by element, list and size through adds and removals, a random pattern of
// adds, queries and removals whose removed states are freed at once (run it under ASan), and the
// metric against OMPL's own distance.
#include <gtest/gtest.h>
#include <cknn/ompl.hpp>

#include <ompl/base/StateSpace.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/datastructures/NearestNeighborsLinear.h>
#include <ompl/util/Exception.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

namespace ob = ompl::base;
using state = ob::State*;

constexpr unsigned seed = 20261212;
// OMPL's samplers draw their seeds from one process-wide generator: seed it before any test runs.
class seed_ompl : public ::testing::Environment {
  void SetUp() override { ompl::RNG::setSeed(seed); }
};
[[maybe_unused]] ::testing::Environment* const seeded =
    ::testing::AddGlobalTestEnvironment(new seed_ompl);

/// Equal distances: the true metric, up to rounding.
bool same_distance(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(a));
}

struct se3_case {
  using adapter = cknn::ompl::se3_nearest_neighbors<state>;
  static std::shared_ptr<ob::StateSpace> make_space() {
    auto s = std::make_shared<ob::SE3StateSpace>();
    ob::RealVectorBounds b(3);
    b.setLow(-1), b.setHigh(1);
    s->setBounds(b);
    return s;
  }
};
struct real_vector_case {
  using adapter = cknn::ompl::real_vector<3>::nearest_neighbors<state>;
  static std::shared_ptr<ob::StateSpace> make_space() {
    auto s = std::make_shared<ob::RealVectorStateSpace>(3);
    s->setBounds(-1, 1);
    return s;
  }
};

/// One state space, the adapter and a linear search over it, both measuring with the space's
/// distance; the states the test allocated are freed with the fixture.
template <class Case>
class ompl_adapter : public ::testing::Test {
 protected:
  ompl_adapter() : space_(Case::make_space()), sampler_(space_->allocStateSampler()) {
    const auto distance = [s = space_.get()](const state& a, const state& b) {
      return s->distance(a, b);
    };
    cknn_.setDistanceFunction(distance);
    linear_.setDistanceFunction(distance);
  }
  ~ompl_adapter() override {
    for (state s : owned_) space_->freeState(s);
  }

  /// A uniformly random state that the fixture frees.
  state owned_state() { return owned_.emplace_back(fresh_state()); }
  /// A uniformly random state that the caller frees.
  state fresh_state() {
    state s = space_->allocState();
    sampler_->sampleUniform(s);
    return s;
  }

  /// Expects a and b to hold elements at the same distances from q, in the same order.
  void expect_same_distances(state q, const std::vector<state>& a, const std::vector<state>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i)
      EXPECT_TRUE(same_distance(space_->distance(q, a[i]), space_->distance(q, b[i])))
          << "result " << i << ": " << space_->distance(q, a[i]) << " vs "
          << space_->distance(q, b[i]);
  }
  /// Expects list() of both structures to give the same elements.
  void expect_same_list() {
    std::vector<state> a, b;
    cknn_.list(a);
    linear_.list(b);
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    EXPECT_EQ(a, b);
  }

  std::shared_ptr<ob::StateSpace> space_;
  ob::StateSamplerPtr sampler_;
  typename Case::adapter cknn_;
  ompl::NearestNeighborsLinear<state> linear_;
  std::vector<state> owned_;
};

using cases = ::testing::Types<se3_case, real_vector_case>;
class case_names {
 public:
  template <class T>
  static std::string GetName(int) {
    return std::is_same_v<T, se3_case> ? "se3" : "real_vector";
  }
};
TYPED_TEST_SUITE(ompl_adapter, cases, case_names);

TYPED_TEST(ompl_adapter, metric_equals_the_state_space_distance) {
  for (int i = 0; i < 2000; ++i) {
    const state a = this->owned_state(), b = this->owned_state();
    const double theirs = this->space_->distance(a, b), ours = this->cknn_.distance(a, b);
    EXPECT_TRUE(same_distance(theirs, ours)) << theirs << " vs " << ours;
  }
}

TYPED_TEST(ompl_adapter, k_and_radius_queries_equal_linear_search_element_by_element) {
  constexpr std::size_t n = 200, k = 10;
  std::vector<state> states;
  for (std::size_t i = 0; i < n; ++i) states.push_back(this->owned_state());
  this->cknn_.add(states);
  this->linear_.add(states);
  ASSERT_EQ(this->cknn_.size(), n);
  this->expect_same_list();

  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> radius(0.0, 2.0);
  std::vector<state> found, truth;
  for (state q : states) {
    const state nearest = this->cknn_.nearest(q);
    EXPECT_EQ(this->space_->distance(q, nearest), 0.0);

    this->cknn_.nearestK(q, k, found);
    this->linear_.nearestK(q, k, truth);
    EXPECT_EQ(found.size(), k);
    this->expect_same_distances(q, found, truth);

    this->cknn_.nearestK(q, 2 * n, found);
    this->linear_.nearestK(q, 2 * n, truth);
    EXPECT_EQ(found.size(), n);
    EXPECT_NE(std::find(found.begin(), found.end(), q), found.end());
    this->expect_same_distances(q, found, truth);

    this->cknn_.nearestR(q, std::numeric_limits<double>::infinity(), found);
    this->linear_.nearestR(q, std::numeric_limits<double>::infinity(), truth);
    EXPECT_EQ(found.size(), n);
    this->expect_same_distances(q, found, truth);

    const double r = radius(rng);
    this->cknn_.nearestR(q, r, found);
    this->linear_.nearestR(q, r, truth);
    this->expect_same_distances(q, found, truth);
  }
}

TYPED_TEST(ompl_adapter, list_and_size_follow_removal_in_reverse_order) {
  constexpr std::size_t n = 200;
  std::vector<state> states;
  for (std::size_t i = 0; i < n; ++i) {
    states.push_back(this->owned_state());
    this->cknn_.add(states.back());
    this->linear_.add(states.back());
    ASSERT_EQ(this->cknn_.size(), i + 1);
  }
  this->expect_same_list();
  for (std::size_t i = n; i-- > 0;) {
    EXPECT_TRUE(this->cknn_.remove(states[i]));
    this->linear_.remove(states[i]);
    EXPECT_FALSE(this->cknn_.remove(states[i])) << "removed twice";
    ASSERT_EQ(this->cknn_.size(), i);
    this->expect_same_list();
  }
  try {
    this->cknn_.nearest(states[0]);
    ADD_FAILURE() << "nearest on an empty structure did not throw";
  } catch (const ompl::Exception& e) {
    EXPECT_STREQ(e.what(), "No elements found in nearest neighbors data structure");
  }
}

TYPED_TEST(ompl_adapter, random_adds_queries_and_removals_never_touch_removed_states) {
  // Removed states are freed right away, as planners do; ASan reports any later use of them.
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::size_t> any_k(1, 30);
  std::uniform_real_distribution<double> any_radius(0.0, 2.0), coin(0.0, 1.0);
  std::vector<state> stored, found, truth;
  for (int round = 0; round < 40; ++round) {
    for (int i = 0; i < 10; ++i) {
      stored.push_back(this->fresh_state());
      this->cknn_.add(stored.back());
      this->linear_.add(stored.back());
    }
    for (int i = 0; i < 10; ++i) {
      const state q = this->fresh_state();
      const std::size_t k = any_k(rng);
      this->cknn_.nearestK(q, k, found);
      this->linear_.nearestK(q, k, truth);
      this->expect_same_distances(q, found, truth);
      const double r = any_radius(rng);
      this->cknn_.nearestR(q, r, found);
      this->linear_.nearestR(q, r, truth);
      this->expect_same_distances(q, found, truth);
      EXPECT_TRUE(same_distance(this->space_->distance(q, this->cknn_.nearest(q)),
                                this->space_->distance(q, this->linear_.nearest(q))));
      this->space_->freeState(q);
    }
    for (std::size_t i = 0; i < stored.size();) {
      if (coin(rng) < 0.5) {
        ++i;
        continue;
      }
      EXPECT_TRUE(this->cknn_.remove(stored[i]));
      EXPECT_TRUE(this->linear_.remove(stored[i]));
      this->space_->freeState(stored[i]);
      stored[i] = stored.back();
      stored.pop_back();
      ASSERT_EQ(this->cknn_.size(), stored.size());
    }
    this->expect_same_list();
  }
  for (state s : stored) this->space_->freeState(s);
}

TYPED_TEST(ompl_adapter, remove_takes_the_element_itself_among_states_at_the_same_place) {
  const state a = this->owned_state(), b = this->owned_state();
  this->space_->copyState(b, a);
  for (int i = 0; i < 20; ++i)
    this->cknn_.add(this->owned_state());  // enough for the tree to split
  this->cknn_.add(a);
  this->cknn_.add(b);
  this->cknn_.add(a);  // twice
  std::vector<state> listed;
  EXPECT_TRUE(this->cknn_.remove(a));
  EXPECT_TRUE(this->cknn_.remove(b));
  this->cknn_.list(listed);
  EXPECT_EQ(std::count(listed.begin(), listed.end(), a), 1);
  EXPECT_EQ(std::count(listed.begin(), listed.end(), b), 0);
  EXPECT_FALSE(this->cknn_.remove(b));
  EXPECT_TRUE(this->cknn_.remove(a));
  EXPECT_FALSE(this->cknn_.remove(a));
  EXPECT_EQ(this->cknn_.size(), 20u);
}

TYPED_TEST(ompl_adapter, negative_or_nan_radius_finds_nothing) {
  const state q = this->owned_state();
  this->cknn_.add(q);
  std::vector<state> found{q};
  this->cknn_.nearestR(q, -1.0, found);
  EXPECT_TRUE(found.empty());
  found = {q};
  this->cknn_.nearestR(q, std::numeric_limits<double>::quiet_NaN(), found);
  EXPECT_TRUE(found.empty());
  this->cknn_.nearestR(q, 0.0, found);
  EXPECT_EQ(found, std::vector<state>{q});
}

TYPED_TEST(ompl_adapter, metric_check_rejects_a_distance_function_unlike_the_adapter) {
  const state a = this->owned_state(), b = this->owned_state();
  this->cknn_.add(a);
  this->cknn_.setDistanceFunction([s = this->space_.get()](const state& x, const state& y) {
    return 2 * s->distance(x, y) + 1;
  });
  EXPECT_THROW(this->cknn_.nearest(b), ompl::Exception);
}

TYPED_TEST(ompl_adapter, metric_check_stops_after_its_first_calls) {
  const state a = this->owned_state(), b = this->owned_state();
  this->cknn_.add(a);
  int calls = 0;
  this->cknn_.setDistanceFunction([&](const state&, const state&) {
    ++calls;
    return 0.0;
  });
  for (int i = 0; i < 3 * cknn::ompl::se3_nearest_neighbors<state>::metric_checks; ++i) {
    try {
      this->cknn_.nearest(b);
    } catch (const ompl::Exception&) {  // a wrong distance function: expected while it is checked
    }
  }
  EXPECT_EQ(calls, cknn::ompl::se3_nearest_neighbors<state>::metric_checks);
}

// ---- elements and bad input ------------------------------------------------------------------

/// What planners store: a pointer to something with a public `state` member.
struct motion {
  ob::State* state;
  int id;
};

TEST(ompl_adapter_elements, pointers_to_a_state_member_are_read_through_it) {
  ob::SE3StateSpace space;
  auto sampler = space.allocStateSampler();
  std::vector<motion> motions(100);
  for (int i = 0; i < 100; ++i) {
    motions[static_cast<std::size_t>(i)] = {space.allocState(), i};
    sampler->sampleUniform(motions[static_cast<std::size_t>(i)].state);
  }
  cknn::ompl::se3_nearest_neighbors<const motion*> nn;
  ompl::NearestNeighborsLinear<const motion*> linear;
  const auto distance = [&](const motion* a, const motion* b) {
    return space.distance(a->state, b->state);
  };
  nn.setDistanceFunction(distance);
  linear.setDistanceFunction(distance);
  for (const motion& m : motions) nn.add(&m), linear.add(&m);
  motion query{space.allocState(), -1};
  std::vector<const motion*> found, truth;
  for (int i = 0; i < 50; ++i) {
    sampler->sampleUniform(query.state);
    EXPECT_EQ(nn.nearest(&query), linear.nearest(&query));
    nn.nearestK(&query, 7, found);
    linear.nearestK(&query, 7, truth);
    EXPECT_EQ(found, truth);
  }
  EXPECT_TRUE(nn.remove(&motions[3]));
  EXPECT_EQ(nn.size(), 99u);
  space.freeState(query.state);
  for (motion& m : motions) space.freeState(m.state);
}

TEST(ompl_adapter_elements, null_elements_and_states_are_rejected) {
  cknn::ompl::se3_nearest_neighbors<motion*> nn;
  motion no_state{nullptr, 0};
  EXPECT_THROW(nn.add(nullptr), std::invalid_argument);
  EXPECT_THROW(nn.add(&no_state), std::invalid_argument);
  cknn::ompl::real_vector<2>::nearest_neighbors<ob::State*> states;
  EXPECT_THROW(states.add(nullptr), std::invalid_argument);
  EXPECT_EQ(nn.size(), 0u);
  EXPECT_EQ(states.size(), 0u);
}

TEST(ompl_adapter_elements, adding_a_vector_with_an_invalid_state_adds_none_of_it) {
  ob::SE3StateSpace space;
  auto sampler = space.allocStateSampler();
  std::vector<state> states(20);
  for (state& s : states) {
    s = space.allocState();
    sampler->sampleUniform(s);
  }
  states[13]->as<ob::SE3StateSpace::StateType>()->setX(std::numeric_limits<double>::quiet_NaN());
  cknn::ompl::se3_nearest_neighbors<state> nn;
  nn.add(states[0]);
  EXPECT_THROW(nn.add(states), std::invalid_argument);
  EXPECT_EQ(nn.size(), 1u);
  std::vector<state> listed;
  nn.list(listed);
  EXPECT_EQ(listed, std::vector<state>{states[0]});
  for (state s : states) space.freeState(s);
}

// ---- SE(3): weights and OMPL's SO(3) distance ---------------------------------------------------

TEST(ompl_adapter_se3, weights_given_to_the_adapter_match_the_subspace_weights) {
  ob::SE3StateSpace space;
  space.setSubspaceWeight(0, 2.5);
  space.setSubspaceWeight(1, 40.0);
  auto sampler = space.allocStateSampler();
  const cknn::ompl::se3_nearest_neighbors<state> nn(2.5, 40.0);
  state a = space.allocState(), b = space.allocState();
  for (int i = 0; i < 1000; ++i) {
    sampler->sampleUniform(a);
    sampler->sampleUniform(b);
    EXPECT_TRUE(same_distance(space.distance(a, b), nn.distance(a, b)));
  }
  space.freeState(a);
  space.freeState(b);
}

TEST(ompl_adapter_se3, weights_must_be_positive_and_finite) {
  EXPECT_THROW(cknn::ompl::se3_nearest_neighbors<state>(0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(cknn::ompl::se3_nearest_neighbors<state>(1.0, -1.0), std::invalid_argument);
  EXPECT_THROW(
      cknn::ompl::se3_nearest_neighbors<state>(1.0, std::numeric_limits<double>::infinity()),
      std::invalid_argument);
}

// Rotations at exact angles from the identity -- 0 (q and -q), pi/4, pi/2 (orthogonal
// quaternions, the largest SO(3) distance) -- and radius queries at exactly those distances: the
// adapter includes the state at the radius, as OMPL's linear search with OMPL's distance does.
TEST(ompl_adapter_se3, radius_queries_include_rotations_at_exactly_the_radius) {
  ob::SE3StateSpace space;
  cknn::ompl::se3_nearest_neighbors<state> nn;
  ompl::NearestNeighborsLinear<state> linear;
  const auto distance = [&space](const state& a, const state& b) { return space.distance(a, b); };
  nn.setDistanceFunction(distance);
  linear.setDistanceFunction(distance);
  const double h = std::sqrt(0.5);
  const std::vector<std::array<double, 4>> rotations{
      {0, 0, 0, 1}, {0, 0, 0, -1}, {h, 0, 0, h}, {1, 0, 0, 0}};
  std::vector<state> states;
  for (const auto& q : rotations) {  // (x, y, z, w), all at the origin
    state s = space.allocState();
    auto* t = s->as<ob::SE3StateSpace::StateType>();
    t->setXYZ(0, 0, 0);
    auto& r = t->rotation();
    r.x = q[0], r.y = q[1], r.z = q[2], r.w = q[3];
    states.push_back(s);
    nn.add(s);
    linear.add(s);
  }
  EXPECT_EQ(nn.distance(states[0], states[1]), 0.0);
  EXPECT_EQ(nn.distance(states[0], states[3]), std::acos(0.0));
  EXPECT_EQ(nn.distance(states[0], states[2]), space.distance(states[0], states[2]));
  for (state p : states) {
    const double radius = space.distance(states[0], p);
    std::vector<state> got, want;
    nn.nearestR(states[0], radius, got);
    linear.nearestR(states[0], radius, want);
    EXPECT_EQ(got.size(), want.size()) << "radius " << radius;
    EXPECT_NE(std::find(got.begin(), got.end(), p), got.end())
        << "the state at exactly radius " << radius;
  }
  for (state s : states) space.freeState(s);
}

// OMPL 1.5's SO3StateSpace::distance returns 0 when |q1 . q2| > 1 - 1e-9; cknn returns the true
// half-angle. This pins that difference (documented in cknn/ompl.hpp) so a change in OMPL shows.
TEST(ompl_adapter_se3, ompl_rounds_rotations_closer_than_its_threshold_to_zero) {
  ob::SE3StateSpace space;
  const cknn::ompl::se3_nearest_neighbors<state> nn;
  state a = space.allocState(), b = space.allocState();
  for (state s : {a, b}) s->as<ob::SE3StateSpace::StateType>()->setXYZ(0.5, -0.25, 1.0);
  a->as<ob::SE3StateSpace::StateType>()->rotation().setAxisAngle(1, 2, 3, 0.7);
  auto& rb = b->as<ob::SE3StateSpace::StateType>()->rotation();
  const double below = 0.9 * cknn::ompl::ompl_so3_zero_radius,
               above = 1.1 * cknn::ompl::ompl_so3_zero_radius;
  rb.setAxisAngle(1, 2, 3,
                  0.7 + 2 * below);  // relative rotation of angle 2 * below: distance below
  EXPECT_EQ(space.distance(a, b), 0.0);
  EXPECT_NEAR(nn.distance(a, b), below, 1e-12);
  rb.setAxisAngle(1, 2, 3, 0.7 + 2 * above);
  EXPECT_NEAR(space.distance(a, b), above, 1e-9);
  EXPECT_NEAR(nn.distance(a, b), above, 1e-12);
  space.freeState(a);
  space.freeState(b);
}

}  // namespace
