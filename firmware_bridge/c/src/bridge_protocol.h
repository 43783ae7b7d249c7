/**
 * @file bridge_protocol.h
 * @brief Constants of the bridge wire protocol v1 (firmware_bridge/PROTOCOL.md). The Python codec
 * (firmware_bridge/codec.py) defines the same values; tests/test_bridge_vectors.py checks they agree.
 */

#ifndef BRIDGE_PROTOCOL_H
#define BRIDGE_PROTOCOL_H

#define BRIDGE_PROTOCOL_VERSION 1
#define BRIDGE_HEADER_BYTES 8
#define BRIDGE_CRC_BYTES 4
#define BRIDGE_MAX_FRAME_BYTES 512 /* decoded: header + payload + CRC */
#define BRIDGE_MAX_PAYLOAD_BYTES 500
#define BRIDGE_MAX_ENCODED_BYTES 515 /* COBS of a maximal frame, delimiter not counted */
#define BRIDGE_MAX_BATCH 24
#define BRIDGE_HELLO_PAYLOAD_BYTES 66
#define BRIDGE_STATUS_PAYLOAD_BYTES 16
#define BRIDGE_REPLY_PAYLOAD_BYTES 8

/** @brief Message types (header byte 1). */
typedef enum {
    BridgeMsgHello = 0x01,
    BridgeMsgImuBatch = 0x02,
    BridgeMsgStatus = 0x03,
    BridgeMsgReply = 0x04,
    BridgeMsgRequestHello = 0x10,
    BridgeMsgStart = 0x11,
    BridgeMsgStop = 0x12,
    BridgeMsgSetOdr = 0x13,
    BridgeMsgSetRanges = 0x14,
} BridgeMsgType;

/** @brief HELLO flags. */
typedef enum {
    BridgeHelloBoot = 0x01,
    BridgeHelloStreaming = 0x02,
    BridgeHelloHasMag = 0x04,
    BridgeHelloHasTemp = 0x08,
} BridgeHelloFlags;

/** @brief IMU batch content flags. */
typedef enum {
    BridgeBatchHasMag = 0x01,
    BridgeBatchHasTemp = 0x02,
} BridgeBatchFlags;

/** @brief REPLY result codes. */
typedef enum {
    BridgeReplyOk = 0,
    BridgeReplyBadLength = 1,
    BridgeReplyBadValue = 2,
    BridgeReplyUnknownCommand = 3,
    BridgeReplySensorError = 4,
} BridgeReplyResult;

/** @brief STATUS device state. */
typedef enum {
    BridgeStateIdle = 0,
    BridgeStateStreaming = 1,
    BridgeStateSensorError = 2,
} BridgeDeviceState;

#endif
