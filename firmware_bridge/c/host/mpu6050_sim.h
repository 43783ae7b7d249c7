/**
 * @file mpu6050_sim.h
 * @brief Register-level MPU-6050 model for the host build (virtual dev board, C unit tests).
 *
 * Models what the firmware relies on (devices.md section 1): reset values (asleep after power-up,
 * WHO_AM_I 0x68), H_RESET, SLEEP freezing the data, register auto-increment except on FIFO_R_W,
 * GYRO/ACCEL_CONFIG full-scale codes converting physical values to counts (saturating s16),
 * SMPLRT_DIV and DLPF_CFG setting the sample rate, standby bits, INT_STATUS data-ready and
 * FIFO-overflow bits cleared on read, a 1024-byte FIFO fed in register order per FIFO_EN that
 * overwrites its oldest bytes when full, FIFO_RST, and the temperature formula.
 * Not modelled: the DLPF itself (the feed is already band-limited), self-test, the aux I2C master.
 */

#ifndef MPU6050_SIM_H
#define MPU6050_SIM_H

#include <stdint.h>

typedef struct {
    uint8_t regs[128];
    uint8_t fifo[1024];
    uint16_t fifoHead; /* index of the oldest byte */
    uint16_t fifoCount;
    uint32_t samples;  /* samples taken since power-up */
} Mpu6050Sim;

/** @brief Power-up state. @param sim Model. */
void Mpu6050SimPowerUp(Mpu6050Sim *sim);

/**
 * @brief Takes one sample (called by the board at every sample instant).
 * @param sim Model.
 * @param accel Specific force in m/s^2, sensor axes.
 * @param gyro Angular rate in rad/s, sensor axes.
 * @param tempC Die temperature in degrees Celsius.
 */
void Mpu6050SimSample(Mpu6050Sim *sim, const double accel[3], const double gyro[3], double tempC);

/**
 * @brief Current sample period.
 * @param sim Model.
 * @return Microseconds: (1 + SMPLRT_DIV) / internal rate (1 kHz, 8 kHz when DLPF_CFG is 0 or 7).
 */
uint32_t Mpu6050SimPeriodUs(const Mpu6050Sim *sim);

/**
 * @brief I2C burst read.
 * @param sim Model.
 * @param reg First register.
 * @param data Destination.
 * @param length Bytes.
 * @return 0.
 */
int32_t Mpu6050SimRead(Mpu6050Sim *sim, uint8_t reg, uint8_t *data, uint16_t length);

/**
 * @brief I2C burst write.
 * @param sim Model.
 * @param reg First register.
 * @param data Bytes.
 * @param length Number of bytes.
 * @return 0.
 */
int32_t Mpu6050SimWrite(Mpu6050Sim *sim, uint8_t reg, const uint8_t *data, uint16_t length);

#endif
