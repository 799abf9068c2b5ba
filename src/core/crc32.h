// core/crc32.h — CRC-32 (IEEE 802.3 polynomial 0xEDB88320, reflected), the checksum of the
// .mtc container. crc32(0, "123456789") == 0xCBF43926.
#pragma once
#include <cstddef>
#include <cstdint>

namespace mtc {
uint32_t crc32_update(uint32_t crc, const void* data, size_t size);
inline uint32_t crc32(const void* data, size_t size) { return crc32_update(0, data, size); }
}  // namespace mtc
