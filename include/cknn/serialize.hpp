#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/serialize.hpp -- saving a kd_tree's values to a stream and loading them into a new tree.
//
// The format (version 1) is binary, in the writing machine's byte order, which it records:
//   "CKNNTREE" | u32 version | u32 byte-order mark 0x01020304 | u32 sizeof(T) |
//   u32 n | the space's descriptor (n bytes) | u64 count | count values, raw | u64 checksum
// where the checksum is FNV-1a over every byte before it. The descriptor names the space's type,
// its dimension and its region-point size, so a file saved from another space is refused (the
// space's parameters, such as weights or p, are the loading tree's). `load`
// validates everything before it builds the tree: a truncated, corrupted or foreign stream, one
// from another format version or byte order, or a value whose key the space rejects, throws
// cknn::format_error and builds nothing. A value is written as `value_bytes<T>` says: raw for
// trivially copyable types, the coefficients of fixed-size Eigen matrices and quaternions, and
// element by element for std::pair and std::tuple of those; specialise it for a type of your own.
// Thread contract: save may run beside inserts and queries under concurrent (it saves the values
// for_each visits); load builds an unshared tree.
//
//   cknn::save(tree, out);                                  // std::ostream opened binary
//   auto copy = cknn::load<decltype(tree)>(in, tree.space());
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <typeinfo>
#include <utility>
#include <vector>

#include "kd_tree.hpp"

namespace cknn {

/// A stream that load() cannot read as a saved tree, with what is wrong with it.
struct format_error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline constexpr std::uint32_t format_version = 1;

/// How a value is written: `size` bytes, by `write(v, out)` and `read(in)`. Defined for trivially
/// copyable types, fixed-size Eigen matrices, Eigen quaternions, and pairs and tuples of those.
template <class T, class = void>
struct value_bytes;

template <class T>
struct value_bytes<T, std::enable_if_t<std::is_trivially_copyable_v<T>>> {
  static constexpr std::size_t size = sizeof(T);
  static void write(const T& v, unsigned char* out) noexcept { std::memcpy(out, &v, size); }
  static T read(const unsigned char* in) noexcept {
    T v;
    std::memcpy(&v, in, size);
    return v;
  }
};

template <class S, int R, int C, int O, int MR, int MC>
struct value_bytes<Eigen::Matrix<S, R, C, O, MR, MC>,
                   std::enable_if_t<(R > 0 && C > 0 && std::is_arithmetic_v<S>)>> {
  using type = Eigen::Matrix<S, R, C, O, MR, MC>;
  static constexpr std::size_t size = sizeof(S) * R * C;
  static void write(const type& v, unsigned char* out) noexcept {
    std::memcpy(out, v.data(), size);
  }
  static type read(const unsigned char* in) noexcept {
    type v;
    std::memcpy(v.data(), in, size);
    return v;
  }
};

template <class S, int O>
struct value_bytes<Eigen::Quaternion<S, O>, std::enable_if_t<std::is_arithmetic_v<S>>> {
  using type = Eigen::Quaternion<S, O>;
  static constexpr std::size_t size = 4 * sizeof(S);
  static void write(const type& v, unsigned char* out) noexcept {
    std::memcpy(out, v.coeffs().data(), size);
  }
  static type read(const unsigned char* in) noexcept {
    type v;
    std::memcpy(v.coeffs().data(), in, size);
    return v;
  }
};

template <class... Ts>
struct value_bytes<std::tuple<Ts...>,
                   std::enable_if_t<!std::is_trivially_copyable_v<std::tuple<Ts...>>>> {
  using type = std::tuple<Ts...>;
  static constexpr std::size_t size = (value_bytes<Ts>::size + ... + 0);
  static void write(const type& v, unsigned char* out) noexcept {
    std::apply(
        [&](const Ts&... x) {
          ((value_bytes<Ts>::write(x, out), out += value_bytes<Ts>::size), ...);
        },
        v);
  }
  static type read(const unsigned char* in) noexcept {
    return read_each(in, std::index_sequence_for<Ts...>{});
  }

 private:
  template <std::size_t... I>
  static type read_each(const unsigned char* in, std::index_sequence<I...>) noexcept {
    constexpr std::array<std::size_t, sizeof...(Ts)> sizes{value_bytes<Ts>::size...};
    auto offset = [&](std::size_t i) {
      std::size_t o = 0;
      for (std::size_t j = 0; j < i; ++j) o += sizes[j];
      return o;
    };
    return type{value_bytes<std::tuple_element_t<I, type>>::read(in + offset(I))...};
  }
};

template <class A, class B>
struct value_bytes<std::pair<A, B>,
                   std::enable_if_t<!std::is_trivially_copyable_v<std::pair<A, B>>>> {
  using type = std::pair<A, B>;
  static constexpr std::size_t size = value_bytes<A>::size + value_bytes<B>::size;
  static void write(const type& v, unsigned char* out) noexcept {
    value_bytes<A>::write(v.first, out);
    value_bytes<B>::write(v.second, out + value_bytes<A>::size);
  }
  static type read(const unsigned char* in) noexcept {
    return {value_bytes<A>::read(in), value_bytes<B>::read(in + value_bytes<A>::size)};
  }
};

namespace detail::serial {

inline constexpr std::array<char, 8> magic{'C', 'K', 'N', 'N', 'T', 'R', 'E', 'E'};
inline constexpr std::uint32_t byte_order_mark = 0x01020304;

/// FNV-1a, 64 bits, over every byte written or read so far.
class checksum {
 public:
  void add(const void* p, std::size_t n) noexcept {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h_ = (h_ ^ b[i]) * 0x100000001b3ull;
  }
  std::uint64_t value() const noexcept { return h_; }

 private:
  std::uint64_t h_ = 0xcbf29ce484222325ull;
};

template <class Space>
std::string descriptor(const Space& s) {
  return std::string(typeid(Space).name()) + " dim " + std::to_string(s.dimension()) + " rp " +
         std::to_string(s.region_point_size());
}

class writer {
 public:
  explicit writer(std::ostream& out) : out_(out) {}
  void bytes(const void* p, std::size_t n) {
    sum_.add(p, n);
    out_.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
  }
  template <class U>
  void word(U v) {
    bytes(&v, sizeof v);
  }
  void finish() {
    const std::uint64_t s = sum_.value();
    out_.write(reinterpret_cast<const char*>(&s), sizeof s);
    if (!out_) throw std::ios_base::failure("cknn::save: the stream failed");
  }

 private:
  std::ostream& out_;
  checksum sum_;
};

class reader {
 public:
  explicit reader(std::istream& in) : in_(in) {}
  void bytes(void* p, std::size_t n, const char* what) {
    in_.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
    if (static_cast<std::size_t>(in_.gcount()) != n)
      throw format_error(std::string("cknn::load: the stream ends inside ") + what);
    sum_.add(p, n);
  }
  template <class U>
  U word(const char* what) {
    U v;
    bytes(&v, sizeof v, what);
    return v;
  }
  void finish() {
    const std::uint64_t expected = sum_.value();
    std::uint64_t stored;
    in_.read(reinterpret_cast<char*>(&stored), sizeof stored);
    if (in_.gcount() != sizeof stored)
      throw format_error("cknn::load: the stream ends before the checksum");
    if (stored != expected) throw format_error("cknn::load: checksum mismatch (corrupted data)");
  }

 private:
  std::istream& in_;
  checksum sum_;
};

}  // namespace detail::serial

/// Writes every value of `tree` to `out` (a binary stream) in the format above.
/// Throws: std::ios_base::failure if the stream fails; std::bad_alloc.
template <class T, class Space, class KeyOf, class Policy, std::size_t LeafSize>
void save(const kd_tree<T, Space, KeyOf, Policy, LeafSize>& tree, std::ostream& out) {
  using codec = value_bytes<T>;
  std::vector<unsigned char> bytes;
  bytes.reserve(tree.size() * codec::size);
  tree.for_each([&](const T& v) {
    bytes.resize(bytes.size() + codec::size);
    codec::write(v, bytes.data() + bytes.size() - codec::size);
  });
  const std::string desc = detail::serial::descriptor(tree.space());
  detail::serial::writer w(out);
  w.bytes(detail::serial::magic.data(), detail::serial::magic.size());
  w.word<std::uint32_t>(format_version);
  w.word<std::uint32_t>(detail::serial::byte_order_mark);
  w.word<std::uint32_t>(static_cast<std::uint32_t>(codec::size));
  w.word<std::uint32_t>(static_cast<std::uint32_t>(desc.size()));
  w.bytes(desc.data(), desc.size());
  w.word<std::uint64_t>(bytes.size() / codec::size);
  w.bytes(bytes.data(), bytes.size());
  w.finish();
}

/// Reads a tree that save() wrote and returns a new Tree over `space` holding its values (a
/// balanced bulk build on up to `threads` threads). Reads nothing past the checksum.
/// Throws: cknn::format_error (see the file comment), and nothing is built; std::bad_alloc.
template <class Tree>
Tree load(std::istream& in, typename Tree::space_type space = {},
          typename Tree::key_of_type key_of = {}, std::size_t threads = 1) {
  using T = typename Tree::value_type;
  using codec = value_bytes<T>;
  detail::serial::reader r(in);
  std::array<char, 8> m;
  r.bytes(m.data(), m.size(), "the header");
  if (m != detail::serial::magic) throw format_error("cknn::load: not a saved cknn tree");
  const auto version = r.word<std::uint32_t>("the header");
  if (version != format_version)
    throw format_error("cknn::load: format version " + std::to_string(version) +
                       ", this library reads version " + std::to_string(format_version));
  if (r.word<std::uint32_t>("the header") != detail::serial::byte_order_mark)
    throw format_error("cknn::load: saved on a machine of another byte order");
  const auto value_size = r.word<std::uint32_t>("the header");
  if (value_size != codec::size)
    throw format_error("cknn::load: values of " + std::to_string(value_size) +
                       " bytes, this tree's are " + std::to_string(codec::size));
  const std::string expected = detail::serial::descriptor(space);
  const auto desc_size = r.word<std::uint32_t>("the header");
  if (desc_size != expected.size())
    throw format_error("cknn::load: saved from another space (this tree's is " + expected + ")");
  std::string desc(desc_size, '\0');
  r.bytes(desc.data(), desc.size(), "the space's descriptor");
  if (desc != expected)
    throw format_error("cknn::load: saved from another space (" + desc + "), this tree's is " +
                       expected);
  const auto count = r.word<std::uint64_t>("the header");
  std::vector<T> values;
  // Read in bounded steps, so that a corrupted count cannot ask for memory the stream lacks.
  std::vector<unsigned char> chunk;
  constexpr std::uint64_t step = 1 << 12;
  for (std::uint64_t done = 0; done < count;) {
    const auto now = static_cast<std::size_t>(std::min(step, count - done));
    chunk.resize(now * codec::size);
    r.bytes(chunk.data(), chunk.size(), "the values");
    for (std::size_t i = 0; i < now; ++i)
      values.push_back(codec::read(chunk.data() + i * codec::size));
    done += now;
  }
  r.finish();
  Tree tree(std::move(space), std::move(key_of));
  try {
    tree.insert(values, threads);
  } catch (const std::invalid_argument& e) {
    throw format_error(std::string("cknn::load: a saved value is invalid for the space: ") +
                       e.what());
  }
  return tree;
}

}  // namespace cknn
