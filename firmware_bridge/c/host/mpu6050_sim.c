/**
 * @file mpu6050_sim.c
 * @brief Register-level MPU-6050 model (see mpu6050_sim.h for what is and is not modelled).
 */

#include "mpu6050_sim.h"
#include <math.h>
#include <string.h>

enum {
    REG_SMPLRT_DIV = 0x19, REG_CONFIG = 0x1A, REG_GYRO_CONFIG = 0x1B, REG_ACCEL_CONFIG = 0x1C,
    REG_FIFO_EN = 0x23, REG_INT_STATUS = 0x3A, REG_ACCEL_XOUT_H = 0x3B, REG_TEMP_OUT_H = 0x41,
    REG_GYRO_XOUT_H = 0x43, REG_USER_CTRL = 0x6A, REG_PWR_MGMT_1 = 0x6B, REG_PWR_MGMT_2 = 0x6C,
    REG_FIFO_COUNT_H = 0x72, REG_FIFO_COUNT_L = 0x73, REG_FIFO_R_W = 0x74, REG_WHO_AM_I = 0x75,
};

#define FIFO_SIZE 1024u
#define G0_M_S2 9.80665
#define RAD_TO_DEG 57.29577951308232

void Mpu6050SimPowerUp(Mpu6050Sim *sim) {
    memset(sim, 0, sizeof *sim);
    sim->regs[REG_PWR_MGMT_1] = 0x40; /* SLEEP */
    sim->regs[REG_WHO_AM_I] = 0x68;
}

static int16_t Saturate(double counts) {
    const double r = floor(counts + 0.5);
    return (int16_t)(r > 32767.0 ? 32767 : r < -32768.0 ? -32768 : r);
}

static void Put16(uint8_t *p, int16_t v) {
    p[0] = (uint8_t)((uint16_t)v >> 8);
    p[1] = (uint8_t)v;
}

static void FifoPush(Mpu6050Sim *sim, const uint8_t *bytes, uint16_t n) {
    for (uint16_t i = 0; i < n; i++) {
        if (sim->fifoCount == FIFO_SIZE) { /* full: overwrite the oldest byte */
            sim->fifoHead = (uint16_t)((sim->fifoHead + 1u) % FIFO_SIZE);
            sim->fifoCount--;
            sim->regs[REG_INT_STATUS] |= 0x10; /* FIFO_OFLOW_INT */
        }
        sim->fifo[(sim->fifoHead + sim->fifoCount) % FIFO_SIZE] = bytes[i];
        sim->fifoCount++;
    }
}

uint32_t Mpu6050SimPeriodUs(const Mpu6050Sim *sim) {
    const uint8_t dlpf = sim->regs[REG_CONFIG] & 0x07;
    const uint32_t internalPeriodUs = (dlpf == 0 || dlpf == 7) ? 125u : 1000u;
    return internalPeriodUs * (1u + sim->regs[REG_SMPLRT_DIV]);
}

void Mpu6050SimSample(Mpu6050Sim *sim, const double accel[3], const double gyro[3], double tempC) {
    static const double gyroLsbPerDps[4] = {131.0, 65.5, 32.8, 16.4};
    if (sim->regs[REG_PWR_MGMT_1] & 0x40) {
        return; /* asleep: data registers frozen */
    }
    const uint8_t standby = sim->regs[REG_PWR_MGMT_2];
    const double gyroLsb = gyroLsbPerDps[(sim->regs[REG_GYRO_CONFIG] >> 3) & 0x03];
    const double accelLsb = (double)(16384 >> ((sim->regs[REG_ACCEL_CONFIG] >> 3) & 0x03));
    for (int k = 0; k < 3; k++) {
        const int16_t a = (standby & (0x20 >> k)) ? 0 : Saturate(accel[k] / G0_M_S2 * accelLsb);
        const int16_t g = (standby & (0x04 >> k)) ? 0 : Saturate(gyro[k] * RAD_TO_DEG * gyroLsb);
        Put16(&sim->regs[REG_ACCEL_XOUT_H + 2 * k], a);
        Put16(&sim->regs[REG_GYRO_XOUT_H + 2 * k], g);
    }
    const int16_t t = (sim->regs[REG_PWR_MGMT_1] & 0x08) ? 0 : Saturate((tempC - 36.53) * 340.0);
    Put16(&sim->regs[REG_TEMP_OUT_H], t);
    sim->regs[REG_INT_STATUS] |= 0x01; /* DATA_RDY_INT */
    sim->samples++;
    if (sim->regs[REG_USER_CTRL] & 0x40) { /* FIFO_EN: register order accel, temp, gyro x, y, z */
        const uint8_t en = sim->regs[REG_FIFO_EN];
        if (en & 0x08) FifoPush(sim, &sim->regs[REG_ACCEL_XOUT_H], 6);
        if (en & 0x80) FifoPush(sim, &sim->regs[REG_TEMP_OUT_H], 2);
        if (en & 0x40) FifoPush(sim, &sim->regs[REG_GYRO_XOUT_H], 2);
        if (en & 0x20) FifoPush(sim, &sim->regs[REG_GYRO_XOUT_H + 2], 2);
        if (en & 0x10) FifoPush(sim, &sim->regs[REG_GYRO_XOUT_H + 4], 2);
    }
}

static uint8_t ReadOne(Mpu6050Sim *sim, uint8_t reg) {
    switch (reg) {
    case REG_INT_STATUS: {
        const uint8_t v = sim->regs[REG_INT_STATUS];
        sim->regs[REG_INT_STATUS] = 0; /* clears on read */
        return v;
    }
    case REG_FIFO_COUNT_H:
        return (uint8_t)(sim->fifoCount >> 8);
    case REG_FIFO_COUNT_L:
        return (uint8_t)sim->fifoCount;
    case REG_FIFO_R_W: {
        if (sim->fifoCount == 0) {
            return 0xFF;
        }
        const uint8_t v = sim->fifo[sim->fifoHead];
        sim->fifoHead = (uint16_t)((sim->fifoHead + 1u) % FIFO_SIZE);
        sim->fifoCount--;
        return v;
    }
    default:
        return reg < sizeof sim->regs ? sim->regs[reg] : 0;
    }
}

int32_t Mpu6050SimRead(Mpu6050Sim *sim, uint8_t reg, uint8_t *data, uint16_t length) {
    for (uint16_t i = 0; i < length; i++) {
        data[i] = ReadOne(sim, reg);
        if (reg != REG_FIFO_R_W) { /* burst reads of FIFO_R_W keep popping the FIFO */
            reg = (uint8_t)((reg + 1u) & 0x7Fu);
        }
    }
    return 0;
}

static void WriteOne(Mpu6050Sim *sim, uint8_t reg, uint8_t value) {
    switch (reg) {
    case REG_PWR_MGMT_1:
        if (value & 0x80) { /* H_RESET: every register back to its reset value */
            Mpu6050SimPowerUp(sim);
            return;
        }
        sim->regs[reg] = value;
        return;
    case REG_USER_CTRL:
        if (value & 0x04) { /* FIFO_RST, self-clearing */
            sim->fifoHead = 0;
            sim->fifoCount = 0;
        }
        sim->regs[reg] = (uint8_t)(value & ~0x05u);
        return;
    case REG_FIFO_R_W:
        FifoPush(sim, &value, 1);
        return;
    case REG_INT_STATUS: case REG_FIFO_COUNT_H: case REG_FIFO_COUNT_L: case REG_WHO_AM_I:
        return; /* read-only */
    default:
        if (reg >= REG_ACCEL_XOUT_H && reg < REG_GYRO_XOUT_H + 6) {
            return; /* read-only data registers */
        }
        if (reg < sizeof sim->regs) {
            sim->regs[reg] = value;
        }
    }
}

int32_t Mpu6050SimWrite(Mpu6050Sim *sim, uint8_t reg, const uint8_t *data, uint16_t length) {
    for (uint16_t i = 0; i < length; i++) {
        WriteOne(sim, reg, data[i]);
        reg = (uint8_t)((reg + 1u) & 0x7Fu);
    }
    return 0;
}
