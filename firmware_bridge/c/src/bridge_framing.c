/**
 * @file bridge_framing.c
 * @brief COBS, CRC-32 and frame sealing. Nibble-table CRC: 64 bytes of flash, ~2x slower than a
 * 1 KB byte table, fast enough for 200 Hz batches on a Cortex-M0+.
 */

#include "bridge_framing.h"
#include "bridge_protocol.h"
#include <string.h>

static const uint32_t crcNibble[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
};

uint32_t BridgeCrc32(const uint8_t *data, size_t length) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < length; i++) {
        crc ^= data[i];
        crc = (crc >> 4) ^ crcNibble[crc & 0x0Fu];
        crc = (crc >> 4) ^ crcNibble[crc & 0x0Fu];
    }
    return crc ^ 0xFFFFFFFFu;
}

size_t BridgeCobsEncode(const uint8_t *input, size_t length, uint8_t *output) {
    size_t codeIndex = 0;
    size_t out = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < length; i++) {
        if (input[i] == 0) {
            output[codeIndex] = code;
            codeIndex = out++;
            code = 1;
        } else {
            output[out++] = input[i];
            code++;
            /* a full 254-byte block at the very end needs no empty block after it */
            if (code == 0xFF && i + 1 < length) {
                output[codeIndex] = code;
                codeIndex = out++;
                code = 1;
            }
        }
    }
    output[codeIndex] = code;
    return out;
}

bool BridgeCobsDecode(const uint8_t *input, size_t length, uint8_t *output, size_t capacity,
                      size_t *decodedLength) {
    size_t in = 0;
    size_t out = 0;
    while (in < length) {
        const uint8_t code = input[in++];
        if (code == 0 || in + (size_t)(code - 1) > length) {
            return false;
        }
        for (uint8_t k = 1; k < code; k++) {
            const uint8_t byte = input[in++];
            if (byte == 0 || out >= capacity) {
                return false;
            }
            output[out++] = byte;
        }
        if (code < 0xFF && in < length) {
            if (out >= capacity) {
                return false;
            }
            output[out++] = 0;
        }
    }
    *decodedLength = out;
    return true;
}

void BridgePutU16(uint8_t *p, uint16_t v) {
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

void BridgePutU32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

void BridgePutF32(uint8_t *p, float v) {
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits); /* IEEE 754 binary32 on every target we support */
    BridgePutU32(p, bits);
}

uint16_t BridgeGetU16(const uint8_t *p) {
    return (uint16_t)(p[0] | (p[1] << 8));
}

uint32_t BridgeGetU32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

float BridgeGetF32(const uint8_t *p) {
    const uint32_t bits = BridgeGetU32(p);
    float v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

void BridgeFramePutHeader(uint8_t *body, uint8_t type, uint16_t seq, uint32_t deviceTimeUs) {
    body[0] = BRIDGE_PROTOCOL_VERSION;
    body[1] = type;
    BridgePutU16(&body[2], seq);
    BridgePutU32(&body[4], deviceTimeUs);
}

size_t BridgeFrameSeal(uint8_t *body, size_t bodyLength, uint8_t *wire) {
    BridgePutU32(&body[bodyLength], BridgeCrc32(body, bodyLength));
    const size_t n = BridgeCobsEncode(body, bodyLength + BRIDGE_CRC_BYTES, wire);
    wire[n] = 0x00;
    return n + 1;
}

bool BridgeFrameOpen(const uint8_t *chunk, size_t length, uint8_t *body, size_t *bodyLength) {
    size_t n;
    if (length > BRIDGE_MAX_ENCODED_BYTES ||
        !BridgeCobsDecode(chunk, length, body, BRIDGE_MAX_FRAME_BYTES, &n) ||
        n < BRIDGE_HEADER_BYTES + BRIDGE_CRC_BYTES) {
        return false;
    }
    n -= BRIDGE_CRC_BYTES;
    if (BridgeCrc32(body, n) != BridgeGetU32(&body[n]) || body[0] != BRIDGE_PROTOCOL_VERSION) {
        return false;
    }
    *bodyLength = n;
    return true;
}
