// SPDX-License-Identifier: BSD-3-Clause
// fuzz_ops_replay: runs the operation fuzzer's checks on saved inputs without libFuzzer, so that
// the corpus and every past crash (tests/fuzz/regressions/) run in the ordinary g++ test build.
// Arguments: files, or folders whose regular files are all run. Exit status 0 when every input
// passes and at least one ran; a failing check aborts.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {
void replay(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  const std::vector<char> bytes{std::istreambuf_iterator<char>(in), {}};
  std::printf("%s (%zu bytes)\n", p.string().c_str(), bytes.size());
  std::fflush(stdout);
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}
}  // namespace

int main(int argc, char** argv) {
  std::size_t ran = 0;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path arg(argv[i]);
    if (std::filesystem::is_directory(arg)) {
      std::vector<std::filesystem::path> files;
      for (const auto& e : std::filesystem::directory_iterator(arg))
        if (e.is_regular_file() && e.path().filename() != "README.md") files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const auto& f : files) replay(f), ++ran;
    } else {
      replay(arg), ++ran;
    }
  }
  std::printf("%zu inputs passed\n", ran);
  return ran > 0 ? 0 : 1;
}
