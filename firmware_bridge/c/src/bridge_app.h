/**
 * @file bridge_app.h
 * @brief The portable firmware: streams MPU-6050 FIFO samples as IMU batches, answers commands,
 * sends HELLO and STATUS. A board port supplies the bus context and a transmit function, calls
 * BridgeAppReceive with host bytes and BridgeAppUpdate from its main loop.
 */

#ifndef BRIDGE_APP_H
#define BRIDGE_APP_H

#include "bridge_command.h"
#include "bridge_mpu6050.h"

/**
 * @brief Transmit function of the port.
 * @param handle Port handle.
 * @param data Complete wire frame (or the single boot delimiter).
 * @param length Bytes.
 * @return true if all bytes were queued, false if nothing was sent (buffer full: frame dropped).
 */
typedef bool (*BridgeTransmitFunction)(void *handle, const uint8_t *data, size_t length);

/** @brief Firmware settings. */
typedef struct {
    uint8_t samplesPerFrame;   /* samples per IMU batch, 1..BRIDGE_MAX_BATCH */
    uint32_t statusPeriodUs;   /* microseconds between STATUS frames while streaming */
    bool autoStart;            /* stream from boot without waiting for START */
    const char *firmwareGit;   /* short git hash, up to 8 characters */
    uint8_t axisMap[3];        /* board mounting: per body axis, sensor axis | 0x80 to negate */
} BridgeAppSettings;

extern const BridgeAppSettings bridgeAppDefaultSettings;

/** @brief Firmware state. All members are private. */
typedef struct {
    BridgeAppSettings settings;
    BridgeMpu6050 mpu;
    BridgeImuContext context;
    BridgeTransmitFunction transmit;
    void *transmitHandle;
    BridgeCommandReceiver receiver;
    BridgeImuBatch batch;
    uint32_t batchTimeUs;
    bool streaming;
    bool sensorError;
    bool helloSent;
    uint16_t seq;
    uint32_t lastStatusUs;
    uint32_t droppedSamples;
    uint32_t framesSent;
    uint8_t wire[BRIDGE_WIRE_BYTES];
} BridgeApp;

/**
 * @brief Boots: sends a lone 0x00 (the host starts clean), initialises the sensor, sends HELLO
 * with the BOOT flag.
 * @param app State.
 * @param settings Firmware settings.
 * @param context Sensor bus.
 * @param transmit Transmit function.
 * @param transmitHandle Passed to transmit.
 * @return BridgeMpu6050Ok, or the sensor error (the firmware still answers commands).
 */
BridgeMpu6050Result BridgeAppInitialise(BridgeApp *app, const BridgeAppSettings *settings,
                                        const BridgeImuContext *context,
                                        BridgeTransmitFunction transmit, void *transmitHandle);

/**
 * @brief Feeds bytes received from the host; complete commands are executed and answered.
 * @param app State.
 * @param data Bytes.
 * @param length Number of bytes.
 */
void BridgeAppReceive(BridgeApp *app, const uint8_t *data, size_t length);

/**
 * @brief Reads the FIFO, timestamps samples, sends full batches and periodic STATUS.
 * @param app State.
 */
void BridgeAppUpdate(BridgeApp *app);

/**
 * @brief Device counters.
 * @param app State.
 * @return STATUS payload as it would be sent now.
 */
BridgeStatus BridgeAppGetStatus(const BridgeApp *app);

#endif
