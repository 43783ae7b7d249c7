/**
 * @file bridge_frame.c
 * @brief Message layouts (little-endian, packed by hand: no struct padding on the wire).
 */

#include "bridge_frame.h"
#include "bridge_framing.h"
#include <string.h>

size_t BridgeFrameHello(const BridgeHello *hello, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire) {
    uint8_t body[BRIDGE_MAX_FRAME_BYTES];
    uint8_t *p = &body[BRIDGE_HEADER_BYTES];
    BridgeFramePutHeader(body, BridgeMsgHello, seq, deviceTimeUs);
    memcpy(p, hello->firmwareVersion, 3);
    p[3] = hello->flags;
    memcpy(&p[4], hello->chip, 16);
    memcpy(&p[20], hello->firmwareGit, 8);
    p[28] = hello->whoAmI;
    p[29] = hello->samplesPerFrame;
    BridgePutU16(&p[30], hello->gyroRangeDps);
    BridgePutU16(&p[32], hello->accelRangeG);
    BridgePutU16(&p[34], hello->magRangeUt);
    BridgePutF32(&p[36], hello->odrHz);
    BridgePutF32(&p[40], hello->gyroScale);
    BridgePutF32(&p[44], hello->accelScale);
    BridgePutF32(&p[48], hello->magScale);
    BridgePutF32(&p[52], hello->tempScale);
    BridgePutF32(&p[56], hello->tempOffset);
    memcpy(&p[60], hello->axisMap, 3);
    memcpy(&p[63], hello->magAxisMap, 3);
    return BridgeFrameSeal(body, BRIDGE_HEADER_BYTES + BRIDGE_HELLO_PAYLOAD_BYTES, wire);
}

size_t BridgeFrameImuBatch(const BridgeImuBatch *batch, uint16_t seq, uint32_t firstSampleTimeUs,
                           uint8_t *wire) {
    uint8_t body[BRIDGE_MAX_FRAME_BYTES];
    if (batch->count == 0 || batch->count > BRIDGE_MAX_BATCH) {
        return 0;
    }
    BridgeFramePutHeader(body, BridgeMsgImuBatch, seq, firstSampleTimeUs);
    uint8_t *p = &body[BRIDGE_HEADER_BYTES];
    p[0] = batch->count;
    p[1] = (uint8_t)((batch->hasMag ? BridgeBatchHasMag : 0) | (batch->hasTemp ? BridgeBatchHasTemp : 0));
    BridgePutU16(&p[2], batch->periodUs);
    p += 4;
    for (uint8_t i = 0; i < batch->count; i++) {
        const BridgeImuRecord *r = &batch->records[i];
        for (int k = 0; k < 3; k++) {
            BridgePutU16(&p[2 * k], (uint16_t)r->accel[k]);
            BridgePutU16(&p[6 + 2 * k], (uint16_t)r->gyro[k]);
        }
        p += 12;
        if (batch->hasMag) {
            for (int k = 0; k < 3; k++) {
                BridgePutU16(&p[2 * k], (uint16_t)r->mag[k]);
            }
            p += 6;
        }
        if (batch->hasTemp) {
            BridgePutU16(p, (uint16_t)r->temp);
            p += 2;
        }
    }
    return BridgeFrameSeal(body, (size_t)(p - body), wire);
}

size_t BridgeFrameStatus(const BridgeStatus *status, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire) {
    uint8_t body[BRIDGE_HEADER_BYTES + BRIDGE_STATUS_PAYLOAD_BYTES + BRIDGE_CRC_BYTES];
    uint8_t *p = &body[BRIDGE_HEADER_BYTES];
    BridgeFramePutHeader(body, BridgeMsgStatus, seq, deviceTimeUs);
    BridgePutU32(&p[0], status->droppedSamples);
    BridgePutU32(&p[4], status->fifoOverflows);
    BridgePutU32(&p[8], status->framesSent);
    BridgePutU16(&p[12], status->rxErrors);
    p[14] = status->state;
    p[15] = 0;
    return BridgeFrameSeal(body, BRIDGE_HEADER_BYTES + BRIDGE_STATUS_PAYLOAD_BYTES, wire);
}

size_t BridgeFrameReply(const BridgeReply *reply, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire) {
    uint8_t body[BRIDGE_HEADER_BYTES + BRIDGE_REPLY_PAYLOAD_BYTES + BRIDGE_CRC_BYTES];
    uint8_t *p = &body[BRIDGE_HEADER_BYTES];
    BridgeFramePutHeader(body, BridgeMsgReply, seq, deviceTimeUs);
    p[0] = reply->commandType;
    p[1] = reply->result;
    BridgePutU16(&p[2], reply->commandSeq);
    BridgePutF32(&p[4], reply->value);
    return BridgeFrameSeal(body, BRIDGE_HEADER_BYTES + BRIDGE_REPLY_PAYLOAD_BYTES, wire);
}

size_t BridgeFrameCommand(const BridgeCommand *command, uint8_t *wire) {
    uint8_t body[BRIDGE_HEADER_BYTES + 4 + BRIDGE_CRC_BYTES];
    size_t n = BRIDGE_HEADER_BYTES;
    BridgeFramePutHeader(body, command->type, command->seq, 0);
    switch (command->type) {
    case BridgeMsgRequestHello:
    case BridgeMsgStart:
    case BridgeMsgStop:
        break;
    case BridgeMsgSetOdr:
        BridgePutU16(&body[n], command->odrHz);
        n += 2;
        break;
    case BridgeMsgSetRanges:
        BridgePutU16(&body[n], command->gyroRangeDps);
        BridgePutU16(&body[n + 2], command->accelRangeG);
        n += 4;
        break;
    default:
        return 0;
    }
    return BridgeFrameSeal(body, n, wire);
}
