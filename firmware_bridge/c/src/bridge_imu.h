/**
 * @file bridge_imu.h
 * @brief Bus context injected into sensor modules (ST stmdev_ctx_t style): the chip code reaches
 * the hardware only through these pointers, so the same code runs on a board, on the host against
 * an emulated register file, and in unit tests.
 */

#ifndef BRIDGE_IMU_H
#define BRIDGE_IMU_H

#include <stdint.h>

typedef struct {
    /**
     * @brief Burst read with register auto-increment (I2C write reg, repeated start, read length).
     * @param handle Port handle.
     * @param reg First register address.
     * @param data Destination of length bytes.
     * @param length Bytes to read.
     * @return 0 on success, non-zero on a bus error (NACK, timeout).
     */
    int32_t (*readRegs)(void *handle, uint8_t reg, uint8_t *data, uint16_t length);
    /**
     * @brief Burst write with register auto-increment.
     * @param handle Port handle.
     * @param reg First register address.
     * @param data Bytes to write.
     * @param length Number of bytes.
     * @return 0 on success, non-zero on a bus error.
     */
    int32_t (*writeRegs)(void *handle, uint8_t reg, const uint8_t *data, uint16_t length);
    /**
     * @brief Blocks for at least the given time.
     * @param handle Port handle.
     * @param ms Milliseconds.
     */
    void (*delayMs)(void *handle, uint32_t ms);
    /**
     * @brief Free-running device clock.
     * @param handle Port handle.
     * @return Microseconds since boot, wrapping at 2^32.
     */
    uint32_t (*nowUs)(void *handle);
    void *handle;
} BridgeImuContext;

#endif
