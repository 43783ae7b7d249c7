/**
 * @file bridge_mpu6050.h
 * @brief InvenSense MPU-6050 over I2C: init sequence of the Linux inv_mpu6050 driver, ranges, ODR,
 * DLPF, and FIFO streaming (accel, temp, gyro: 14 bytes per sample) with overflow recovery.
 * Register facts: shared/docs/devices.md section 1 (KERNEL inv_mpu_iio.h, inv_mpu_core.c).
 */

#ifndef BRIDGE_MPU6050_H
#define BRIDGE_MPU6050_H

#include "bridge_frame.h"
#include "bridge_imu.h"
#include <stdbool.h>
#include <stdint.h>

#define BRIDGE_MPU6050_REG_SMPLRT_DIV 0x19
#define BRIDGE_MPU6050_REG_CONFIG 0x1A
#define BRIDGE_MPU6050_REG_GYRO_CONFIG 0x1B
#define BRIDGE_MPU6050_REG_ACCEL_CONFIG 0x1C
#define BRIDGE_MPU6050_REG_FIFO_EN 0x23
#define BRIDGE_MPU6050_REG_INT_ENABLE 0x38
#define BRIDGE_MPU6050_REG_INT_STATUS 0x3A
#define BRIDGE_MPU6050_REG_ACCEL_XOUT_H 0x3B
#define BRIDGE_MPU6050_REG_USER_CTRL 0x6A
#define BRIDGE_MPU6050_REG_PWR_MGMT_1 0x6B
#define BRIDGE_MPU6050_REG_PWR_MGMT_2 0x6C
#define BRIDGE_MPU6050_REG_FIFO_COUNT_H 0x72
#define BRIDGE_MPU6050_REG_FIFO_R_W 0x74
#define BRIDGE_MPU6050_REG_WHO_AM_I 0x75
#define BRIDGE_MPU6050_WHO_AM_I 0x68
#define BRIDGE_MPU6050_FIFO_BYTES 1024
#define BRIDGE_MPU6050_FIFO_SAMPLE_BYTES 14
#define BRIDGE_MPU6050_FIFO_MARGIN_SAMPLES 3 /* Linux inv_mpu_ring.c: reset with 3 frames of room left */
#define BRIDGE_MPU6050_INT_FIFO_OFLOW 0x10
#define BRIDGE_MPU6050_INT_DATA_RDY 0x01

/** @brief Configuration. */
typedef struct {
    uint16_t odrHz;        /* Hz, 4..1000; applied as 1000 / (1 + SMPLRT_DIV) */
    uint16_t gyroRangeDps; /* degrees per second: 250, 500, 1000 or 2000 */
    uint16_t accelRangeG;  /* g: 2, 4, 8 or 16 */
    uint8_t dlpfCode;      /* CONFIG.DLPF_CFG 1..6 (1 kHz internal rate); 3 = 44/42 Hz */
} BridgeMpu6050Settings;

extern const BridgeMpu6050Settings bridgeMpu6050DefaultSettings;

/** @brief Result codes. */
typedef enum {
    BridgeMpu6050Ok = 0,
    BridgeMpu6050BusError,
    BridgeMpu6050WrongChip,
    BridgeMpu6050BadSetting,
} BridgeMpu6050Result;

/** @brief Driver state. All members are private. */
typedef struct {
    BridgeImuContext context;
    BridgeMpu6050Settings settings;
    uint8_t whoAmI;
    uint16_t periodUs;
    float odrHz;
    uint32_t fifoOverflows;
} BridgeMpu6050;

/**
 * @brief Resets and wakes the chip (PWR_MGMT_1 reset, 100 ms, wake with PLL), checks WHO_AM_I.
 * Clones with another WHO_AM_I are accepted when the data path works (devices.md 1.1); only 0x00
 * and 0xFF (nothing on the bus) are refused.
 * @param mpu Driver state.
 * @param context Bus functions.
 * @return BridgeMpu6050Ok, BusError or WrongChip.
 */
BridgeMpu6050Result BridgeMpu6050Initialise(BridgeMpu6050 *mpu, const BridgeImuContext *context);

/**
 * @brief Applies ranges, ODR and DLPF, enables the FIFO for accel + temp + gyro and resets it.
 * @param mpu Driver state.
 * @param settings New settings (validated; on BadSetting nothing changes).
 * @return Result.
 */
BridgeMpu6050Result BridgeMpu6050SetSettings(BridgeMpu6050 *mpu, const BridgeMpu6050Settings *settings);

/**
 * @brief Discards the FIFO content and clears the overflow flag.
 * @param mpu Driver state.
 * @return Result.
 */
BridgeMpu6050Result BridgeMpu6050ResetFifo(BridgeMpu6050 *mpu);

/**
 * @brief Reads whole samples from the FIFO; a partial sample (count not a multiple of 14 bytes: the
 * chip is writing it) stays for the next call. On overflow (INT_STATUS.FIFO_OFLOW, or no more than
 * BRIDGE_MPU6050_FIFO_MARGIN_SAMPLES samples of room left) the FIFO is reset, *overflowed is set and
 * 0 returned.
 * @param mpu Driver state.
 * @param records Destination.
 * @param maxRecords Capacity of records.
 * @param overflowed Set true when the FIFO overflowed since the last call.
 * @return Number of samples read, or -1 on a bus error.
 */
int BridgeMpu6050ReadFifo(BridgeMpu6050 *mpu, BridgeImuRecord *records, int maxRecords, bool *overflowed);

/**
 * @brief Fills the sensor part of a HELLO (chip, WHO_AM_I, ranges, ODR, LSB-to-SI scales).
 * @param mpu Driver state.
 * @param hello Destination (other fields untouched).
 */
void BridgeMpu6050Describe(const BridgeMpu6050 *mpu, BridgeHello *hello);

/**
 * @brief Sample period.
 * @param mpu Driver state.
 * @return Microseconds between samples at the applied ODR (rounded).
 */
uint16_t BridgeMpu6050PeriodUs(const BridgeMpu6050 *mpu);

/**
 * @brief Settings in effect.
 * @param mpu Driver state.
 * @return Settings (odrHz as requested; see BridgeMpu6050OdrHz for the applied rate).
 */
BridgeMpu6050Settings BridgeMpu6050GetSettings(const BridgeMpu6050 *mpu);

/**
 * @brief Applied output data rate.
 * @param mpu Driver state.
 * @return Hz.
 */
float BridgeMpu6050OdrHz(const BridgeMpu6050 *mpu);

#endif
