// SPDX-License-Identifier: MIT
#include "restyle/io/checksum.hpp"

#include <array>

namespace restyle::io {
namespace {

// Table-driven reflected CRC-32, polynomial 0xEDB88320; the table is built at
// compile time so that there is no first-call initialisation to race on.
constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

}  // namespace

std::uint32_t crc32(std::uint32_t crc, std::string_view bytes) {
  std::uint32_t c = ~crc;
  for (char ch : bytes) c = kCrcTable[(c ^ static_cast<unsigned char>(ch)) & 0xFFu] ^ (c >> 8);
  return ~c;
}

}  // namespace restyle::io
