#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/workloads.hpp -- the keys every structure is measured on, and the brute-force oracle.
//
// A workload is a space, a vector of keys and a name. Keys [0, data) are the values inserted (a
// run of size n inserts the first n); keys [data, data + queries) are query points drawn from the
// same distribution and never inserted. Structures store and return key ids (std::uint32_t), so
// every structure answers in the same terms and the oracle can recompute distances from ids.
// The oracle is a plain loop over space.distance, independent of every structure under test.
// Thread contract: a workload is immutable once built and read from any thread.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include <cknn/cknn.hpp>

namespace cknn_bench {

using id_t = std::uint32_t;

/// A uniformly random rotation (Shoemake's subgroup algorithm). Eigen's constructor takes
/// (w, x, y, z).
inline Eigen::Quaterniond uniform_rotation(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double u1 = u(rng), u2 = 2 * std::numbers::pi * u(rng), u3 = 2 * std::numbers::pi * u(rng);
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  return Eigen::Quaterniond(b * std::cos(u3), a * std::sin(u2), a * std::cos(u2), b * std::sin(u3));
}

struct r3_keys {
  using space_type = cknn::l2<3>;
  using key_type = Eigen::Vector3d;
  static constexpr const char* name = "r3";
  static constexpr int dimension = 3;
  static space_type space() { return {}; }
  /// Uniform in the unit cube.
  static key_type draw(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double x = u(rng), y = u(rng), z = u(rng);
    return {x, y, z};
  }
};

struct so3_keys {
  using space_type = cknn::so3<>;
  using key_type = Eigen::Quaterniond;
  static constexpr const char* name = "so3";
  static constexpr int dimension = 3;
  static space_type space() { return {}; }
  static key_type draw(std::mt19937_64& rng) { return uniform_rotation(rng); }
};

/// SE(3) keys: position uniform in [Lo, Hi]^3, rotation uniform, under the se3 metric with
/// position weight 1 and rotation weight RotationWeight.
template <double Lo, double Hi, double RotationWeight>
struct se3_uniform_keys {
  using space_type = cknn::se3<>;
  using key_type = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
  static constexpr int dimension = 6;
  static constexpr double rotation_weight = RotationWeight;
  static space_type space() { return {1.0, rotation_weight}; }
  static key_type draw(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(Lo, Hi);
    const double x = u(rng), y = u(rng), z = u(rng);
    return {Eigen::Vector3d{x, y, z}, uniform_rotation(rng)};
  }
};

/// The paper's setting: position uniform in [-250, 250]^3, rotation weight 100.
struct se3_keys : se3_uniform_keys<-250.0, 250.0, 100.0> {
  static constexpr const char* name = "se3";
};

/// OMPL's default SE(3) scaling: a unit workspace ([0, 1]^3) and rotation weight 1, where the
/// rotation dominates the distance (up to pi/2 against sqrt 3 for the position).
struct se3_unit_keys : se3_uniform_keys<0.0, 1.0, 1.0> {
  static constexpr const char* name = "se3-unit";
};

template <class Keys>
struct workload {
  using keys_type = Keys;
  using space_type = typename Keys::space_type;
  using key_type = typename Keys::key_type;

  workload(std::size_t data_count, std::size_t query_count, std::uint64_t seed)
      : space(Keys::space()), data(data_count), queries(query_count) {
    std::mt19937_64 rng(seed);
    keys.reserve(data + queries);
    for (std::size_t i = 0; i < data + queries; ++i) keys.push_back(Keys::draw(rng));
  }
  const key_type& key(id_t i) const { return keys[i]; }
  id_t query(std::size_t i) const { return static_cast<id_t>(data + i % queries); }
  double distance(id_t a, id_t b) const { return space.distance(keys[a], keys[b]); }

  space_type space;
  std::size_t data, queries;
  std::vector<key_type> keys;  // Eigen types with fixed size: the default allocator aligns them
};

/// Brute-force answers for a sample of queries against the first n keys.
struct oracle_answer {
  id_t query;
  double nearest;                 // distance of the nearest key
  std::vector<double> k_nearest;  // the k smallest distances, ascending
  std::vector<double> within;     // every distance <= radius, ascending
};

struct oracle {
  std::size_t n = 0, k = 0;
  double radius = 0;  // chosen so that a query finds about k keys within it
  std::vector<oracle_answer> answers;
};

/// Answers `samples` queries by scanning all n keys; the radius is the median k-th nearest
/// distance of the first few queries.
template <class W>
oracle make_oracle(const W& w, std::size_t n, std::size_t samples, std::size_t k) {
  oracle o;
  o.n = n, o.k = k;
  std::vector<double> d(n);
  auto scan = [&](id_t q) {
    for (std::size_t i = 0; i < n; ++i) d[i] = w.distance(static_cast<id_t>(i), q);
  };
  const std::size_t kk = std::min(k, n);
  std::vector<double> kth;
  for (std::size_t s = 0; s < std::min<std::size_t>(samples, 9); ++s) {
    scan(w.query(s));
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(kk - 1), d.end());
    kth.push_back(d[kk - 1]);
  }
  std::nth_element(kth.begin(), kth.begin() + static_cast<std::ptrdiff_t>(kth.size() / 2),
                   kth.end());
  o.radius = kth[kth.size() / 2];
  for (std::size_t s = 0; s < samples; ++s) {
    oracle_answer a;
    a.query = w.query(s);
    scan(a.query);
    for (double x : d)
      if (x <= o.radius) a.within.push_back(x);
    std::sort(a.within.begin(), a.within.end());
    std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(kk), d.end());
    a.k_nearest.assign(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(kk));
    a.nearest = a.k_nearest.front();
    o.answers.push_back(std::move(a));
  }
  return o;
}

}  // namespace cknn_bench
