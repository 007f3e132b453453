// SPDX-License-Identifier: MIT
#pragma once

#include <cstdint>
#include <string_view>

namespace restyle::io {

// CRC-32 (IEEE 802.3, the polynomial of zlib and PNG) of `bytes`, continuing
// `crc`, the CRC-32 of what came before them (0 before anything):
// crc32(crc32(0, a), b) == crc32(0, a + b). The style library file checks its
// payload with it, a native recording each record (docs/PROTOCOL.md).
std::uint32_t crc32(std::uint32_t crc, std::string_view bytes);

}  // namespace restyle::io
