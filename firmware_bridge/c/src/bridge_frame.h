/**
 * @file bridge_frame.h
 * @brief Builders for the device -> host messages (HELLO, IMU batch, STATUS, REPLY) and for host ->
 * device commands (used by tests and host tools). Each builder writes a complete wire frame
 * (COBS + 0x00 delimiter) into a buffer of BRIDGE_WIRE_BYTES and returns its length.
 */

#ifndef BRIDGE_FRAME_H
#define BRIDGE_FRAME_H

#include "bridge_protocol.h"
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define BRIDGE_WIRE_BYTES (BRIDGE_MAX_ENCODED_BYTES + 1)

/** @brief Device information (payload of HELLO). Physical value = raw count * scale. */
typedef struct {
    uint8_t firmwareVersion[3];  /* major, minor, patch */
    uint8_t flags;               /* BridgeHelloFlags */
    char chip[16];               /* ASCII, NUL-padded */
    char firmwareGit[8];         /* ASCII short hash, NUL-padded */
    uint8_t whoAmI;              /* chip identity register value */
    uint8_t samplesPerFrame;     /* samples per IMU batch when streaming */
    uint16_t gyroRangeDps;       /* degrees per second, full scale */
    uint16_t accelRangeG;        /* g, full scale */
    uint16_t magRangeUt;         /* microtesla, full scale; 0 = no magnetometer */
    float odrHz;                 /* Hz, applied output data rate */
    float gyroScale;             /* rad/s per LSB */
    float accelScale;            /* m/s^2 per LSB */
    float magScale;              /* uT per LSB; 0 = no magnetometer */
    float tempScale;             /* degrees Celsius per LSB */
    float tempOffset;            /* degrees Celsius at raw 0 */
    uint8_t axisMap[3];          /* per body axis x,y,z: bits 1:0 sensor axis, bit 7 negate */
    uint8_t magAxisMap[3];       /* same for the magnetometer */
} BridgeHello;

/** @brief One sample of raw counts, sensor axes. */
typedef struct {
    int16_t accel[3]; /* LSB, see BridgeHello.accelScale */
    int16_t gyro[3];  /* LSB, see BridgeHello.gyroScale */
    int16_t mag[3];   /* LSB, see BridgeHello.magScale (sent only with BridgeBatchHasMag) */
    int16_t temp;     /* LSB, see BridgeHello.tempScale (sent only with BridgeBatchHasTemp) */
} BridgeImuRecord;

/** @brief Consecutive samples periodUs apart; the frame's device time is the first sample's. */
typedef struct {
    uint16_t periodUs; /* microseconds between samples */
    uint8_t count;     /* 1..BRIDGE_MAX_BATCH */
    bool hasMag;
    bool hasTemp;
    BridgeImuRecord records[BRIDGE_MAX_BATCH];
} BridgeImuBatch;

/** @brief Device counters since boot (payload of STATUS). */
typedef struct {
    uint32_t droppedSamples; /* samples lost on the device (FIFO overflow, TX buffer full) */
    uint32_t fifoOverflows;  /* sensor FIFO overflows */
    uint32_t framesSent;     /* frames handed to the transport */
    uint16_t rxErrors;       /* host -> device frames rejected (COBS, CRC, length) */
    uint8_t state;           /* BridgeDeviceState */
} BridgeStatus;

/** @brief Answer to one command (payload of REPLY). */
typedef struct {
    uint8_t commandType; /* BridgeMsgType of the command */
    uint8_t result;      /* BridgeReplyResult */
    uint16_t commandSeq; /* seq of the command frame */
    float value;         /* SET_ODR: applied ODR in Hz; otherwise 0 */
} BridgeReply;

/** @brief A host -> device command. */
typedef struct {
    uint8_t type;          /* BridgeMsgType */
    uint16_t seq;          /* frame seq */
    uint16_t odrHz;        /* SET_ODR: Hz */
    uint16_t gyroRangeDps; /* SET_RANGES: degrees per second, 0 = unchanged */
    uint16_t accelRangeG;  /* SET_RANGES: g, 0 = unchanged */
    uint8_t result;        /* parse result: BridgeReplyOk, BadLength or UnknownCommand */
} BridgeCommand;

/**
 * @brief Builds a HELLO frame.
 * @param hello Device information.
 * @param seq Frame sequence number.
 * @param deviceTimeUs Device time in microseconds.
 * @param wire Destination of BRIDGE_WIRE_BYTES.
 * @return Wire length in bytes.
 */
size_t BridgeFrameHello(const BridgeHello *hello, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire);

/**
 * @brief Builds an IMU batch frame.
 * @param batch Samples (count must be 1..BRIDGE_MAX_BATCH).
 * @param seq Frame sequence number.
 * @param firstSampleTimeUs Device time of the first sample in microseconds.
 * @param wire Destination of BRIDGE_WIRE_BYTES.
 * @return Wire length in bytes, 0 if count is out of range.
 */
size_t BridgeFrameImuBatch(const BridgeImuBatch *batch, uint16_t seq, uint32_t firstSampleTimeUs,
                           uint8_t *wire);

/**
 * @brief Builds a STATUS frame.
 * @param status Counters.
 * @param seq Frame sequence number.
 * @param deviceTimeUs Device time in microseconds.
 * @param wire Destination of BRIDGE_WIRE_BYTES.
 * @return Wire length in bytes.
 */
size_t BridgeFrameStatus(const BridgeStatus *status, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire);

/**
 * @brief Builds a REPLY frame.
 * @param reply Answer.
 * @param seq Frame sequence number.
 * @param deviceTimeUs Device time in microseconds.
 * @param wire Destination of BRIDGE_WIRE_BYTES.
 * @return Wire length in bytes.
 */
size_t BridgeFrameReply(const BridgeReply *reply, uint16_t seq, uint32_t deviceTimeUs, uint8_t *wire);

/**
 * @brief Builds a host -> device command frame (device time field 0).
 * @param command Command (type, seq and the fields its type uses).
 * @param wire Destination of BRIDGE_WIRE_BYTES.
 * @return Wire length in bytes, 0 for a type that is not a command.
 */
size_t BridgeFrameCommand(const BridgeCommand *command, uint8_t *wire);

#endif
