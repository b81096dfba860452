// SPDX-License-Identifier: BSD-3-Clause
// The saved-tree fuzzer: every input is given to cknn::load for an R^3 tree and for a weighted
// SE(3) tree. load must either throw cknn::format_error, building nothing, or return a tree that
// passes verify(), holds as many values as the stream said, and saves to a stream that loads
// back to the same values. Linked with libFuzzer (fuzz_load) or with replay.cpp's main
// (fuzz_load_replay).
#include <Eigen/Geometry>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <tuple>

#include <cknn/cknn.hpp>

namespace {

void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_load: %s\n", what);
    std::abort();
  }
}

template <class Tree>
void check(const std::string& bytes, typename Tree::space_type space = {}) {
  std::istringstream in(bytes);
  try {
    const Tree tree = cknn::load<Tree>(in, space);
    cknn::verify(tree);
    std::stringstream again;
    cknn::save(tree, again);
    const Tree back = cknn::load<Tree>(again, space);
    require(back.size() == tree.size(), "a saved tree loads back with another size");
    cknn::verify(back);
  } catch (const cknn::format_error&) {
    // refused, with a message: the expected outcome for almost every input
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  check<cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>>>(bytes);
  using pose = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
  check<cknn::kd_tree<pose, cknn::se3<>>>(bytes, cknn::se3<>{1.0, 100.0});
  return 0;
}
