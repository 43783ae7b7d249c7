/**
 * @file bridge_framing.h
 * @brief COBS byte stuffing and CRC-32 (ISO-HDLC, as zlib), and sealing/opening of whole frames.
 *
 * Frame on the wire: COBS(header || payload || crc32_le(header || payload)) followed by 0x00.
 */

#ifndef BRIDGE_FRAMING_H
#define BRIDGE_FRAMING_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/**
 * @brief CRC-32/ISO-HDLC: poly 0x04C11DB7 (reflected 0xEDB88320), init 0xFFFFFFFF, refin/refout,
 * xorout 0xFFFFFFFF. Check value for ASCII "123456789" is 0xCBF43926.
 * @param data Bytes.
 * @param length Number of bytes.
 * @return CRC value.
 */
uint32_t BridgeCrc32(const uint8_t *data, size_t length);

/**
 * @brief COBS-encodes data (no 0x00 in the output, no delimiter appended).
 * @param input Bytes to encode.
 * @param length Number of input bytes.
 * @param output Destination, at least length + 1 + length / 254 bytes.
 * @return Number of bytes written.
 */
size_t BridgeCobsEncode(const uint8_t *input, size_t length, uint8_t *output);

/**
 * @brief COBS-decodes one chunk (without its delimiter).
 * @param input Encoded bytes.
 * @param length Number of encoded bytes.
 * @param output Destination.
 * @param capacity Size of output in bytes.
 * @param decodedLength Receives the number of decoded bytes.
 * @return false on a zero byte, a code running past the input, or output overflow.
 */
bool BridgeCobsDecode(const uint8_t *input, size_t length, uint8_t *output, size_t capacity,
                      size_t *decodedLength);

/**
 * @brief Writes the 8-byte header (version, type, seq, device time) at the start of body.
 * @param body Frame body, at least BRIDGE_HEADER_BYTES.
 * @param type Message type.
 * @param seq Frame sequence number (wraps at 2^16).
 * @param deviceTimeUs Device time in microseconds (wraps at 2^32).
 */
void BridgeFramePutHeader(uint8_t *body, uint8_t type, uint16_t seq, uint32_t deviceTimeUs);

/**
 * @brief Appends the CRC to body, COBS-encodes it into wire and appends the 0x00 delimiter.
 * @param body Header + payload, with BRIDGE_CRC_BYTES of room after bodyLength.
 * @param bodyLength Bytes of header + payload (at most BRIDGE_MAX_FRAME_BYTES - 4).
 * @param wire Destination, at least BRIDGE_MAX_ENCODED_BYTES + 1 bytes.
 * @return Bytes to send.
 */
size_t BridgeFrameSeal(uint8_t *body, size_t bodyLength, uint8_t *wire);

/**
 * @brief Decodes one chunk and checks length, CRC and protocol version.
 * @param chunk Encoded chunk without delimiter.
 * @param length Chunk length in bytes.
 * @param body Receives header + payload (BRIDGE_MAX_FRAME_BYTES bytes).
 * @param bodyLength Receives header + payload length (CRC removed).
 * @return false if the chunk is not a valid frame.
 */
bool BridgeFrameOpen(const uint8_t *chunk, size_t length, uint8_t *body, size_t *bodyLength);

/* Little-endian field helpers (portable: no unaligned access, no type punning). */
void BridgePutU16(uint8_t *p, uint16_t v);
void BridgePutU32(uint8_t *p, uint32_t v);
void BridgePutF32(uint8_t *p, float v);
uint16_t BridgeGetU16(const uint8_t *p);
uint32_t BridgeGetU32(const uint8_t *p);
float BridgeGetF32(const uint8_t *p);

#endif
