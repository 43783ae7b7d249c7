/**
 * @file bridge_mpu6050.c
 * @brief MPU-6050 driver (register facts: devices.md 1.2 to 1.4).
 */

#include "bridge_mpu6050.h"
#include <string.h>

#define DEG_TO_RAD 0.017453292519943295
#define G0_M_S2 9.80665

const BridgeMpu6050Settings bridgeMpu6050DefaultSettings = {
    .odrHz = 200,
    .gyroRangeDps = 2000,
    .accelRangeG = 8,
    .dlpfCode = 3,
};

static int32_t WriteReg(BridgeMpu6050 *mpu, uint8_t reg, uint8_t value) {
    return mpu->context.writeRegs(mpu->context.handle, reg, &value, 1);
}

static int32_t ReadRegs(BridgeMpu6050 *mpu, uint8_t reg, uint8_t *data, uint16_t length) {
    return mpu->context.readRegs(mpu->context.handle, reg, data, length);
}

static int GyroCode(uint16_t dps) {
    switch (dps) {
    case 250: return 0;
    case 500: return 1;
    case 1000: return 2;
    case 2000: return 3;
    default: return -1;
    }
}

static int AccelCode(uint16_t g) {
    switch (g) {
    case 2: return 0;
    case 4: return 1;
    case 8: return 2;
    case 16: return 3;
    default: return -1;
    }
}

BridgeMpu6050Result BridgeMpu6050Initialise(BridgeMpu6050 *mpu, const BridgeImuContext *context) {
    memset(mpu, 0, sizeof *mpu);
    mpu->context = *context;
    uint8_t who = 0;
    if (WriteReg(mpu, BRIDGE_MPU6050_REG_PWR_MGMT_1, 0x80) != 0) { /* H_RESET */
        return BridgeMpu6050BusError;
    }
    mpu->context.delayMs(mpu->context.handle, 100);   /* INV_MPU6050_POWER_UP_TIME */
    if (WriteReg(mpu, BRIDGE_MPU6050_REG_PWR_MGMT_1, 0x01) != 0) { /* wake, CLKSEL = PLL gyro X */
        return BridgeMpu6050BusError;
    }
    mpu->context.delayMs(mpu->context.handle, 10);
    if (ReadRegs(mpu, BRIDGE_MPU6050_REG_WHO_AM_I, &who, 1) != 0) {
        return BridgeMpu6050BusError;
    }
    mpu->whoAmI = who;
    if (who == 0x00 || who == 0xFF) {
        return BridgeMpu6050WrongChip;
    }
    return BridgeMpu6050SetSettings(mpu, &bridgeMpu6050DefaultSettings);
}

BridgeMpu6050Result BridgeMpu6050SetSettings(BridgeMpu6050 *mpu, const BridgeMpu6050Settings *settings) {
    const int gyroCode = GyroCode(settings->gyroRangeDps);
    const int accelCode = AccelCode(settings->accelRangeG);
    if (gyroCode < 0 || accelCode < 0 || settings->odrHz < 4 || settings->odrHz > 1000 ||
        settings->dlpfCode < 1 || settings->dlpfCode > 6) {
        return BridgeMpu6050BadSetting;
    }
    /* internal rate 1 kHz with the DLPF on; rate = 1000 / (1 + div), div rounded to nearest */
    const uint32_t div = (2000u / settings->odrHz + 1u) / 2u - 1u;
    const uint8_t writes[][2] = {
        {BRIDGE_MPU6050_REG_FIFO_EN, 0x00},
        {BRIDGE_MPU6050_REG_CONFIG, settings->dlpfCode},
        {BRIDGE_MPU6050_REG_GYRO_CONFIG, (uint8_t)(gyroCode << 3)},
        {BRIDGE_MPU6050_REG_ACCEL_CONFIG, (uint8_t)(accelCode << 3)},
        {BRIDGE_MPU6050_REG_SMPLRT_DIV, (uint8_t)div},
        {BRIDGE_MPU6050_REG_PWR_MGMT_2, 0x00}, /* all axes out of standby */
        {BRIDGE_MPU6050_REG_INT_ENABLE, 0x01}, /* DATA_RDY_EN */
    };
    for (size_t i = 0; i < sizeof writes / sizeof writes[0]; i++) {
        if (WriteReg(mpu, writes[i][0], writes[i][1]) != 0) {
            return BridgeMpu6050BusError;
        }
    }
    mpu->context.delayMs(mpu->context.handle, 60); /* gyro start-up */
    mpu->settings = *settings;
    mpu->odrHz = 1000.0f / (float)(1u + div);
    mpu->periodUs = (uint16_t)(1000u * (1u + div));
    if (WriteReg(mpu, BRIDGE_MPU6050_REG_FIFO_EN, 0xF8) != 0) { /* TEMP, XG, YG, ZG, ACCEL */
        return BridgeMpu6050BusError;
    }
    return BridgeMpu6050ResetFifo(mpu);
}

BridgeMpu6050Result BridgeMpu6050ResetFifo(BridgeMpu6050 *mpu) {
    uint8_t status;
    if (WriteReg(mpu, BRIDGE_MPU6050_REG_USER_CTRL, 0x04) != 0 || /* FIFO_RST */
        WriteReg(mpu, BRIDGE_MPU6050_REG_USER_CTRL, 0x40) != 0 || /* FIFO_EN */
        ReadRegs(mpu, BRIDGE_MPU6050_REG_INT_STATUS, &status, 1) != 0) { /* clears on read */
        return BridgeMpu6050BusError;
    }
    return BridgeMpu6050Ok;
}

static int16_t Be16(const uint8_t *p) {
    return (int16_t)(uint16_t)((p[0] << 8) | p[1]);
}

int BridgeMpu6050ReadFifo(BridgeMpu6050 *mpu, BridgeImuRecord *records, int maxRecords, bool *overflowed) {
    uint8_t status;
    uint8_t countBytes[2];
    *overflowed = false;
    if (ReadRegs(mpu, BRIDGE_MPU6050_REG_INT_STATUS, &status, 1) != 0 ||
        ReadRegs(mpu, BRIDGE_MPU6050_REG_FIFO_COUNT_H, countBytes, 2) != 0) {
        return -1;
    }
    const uint16_t count = (uint16_t)((countBytes[0] << 8) | countBytes[1]);
    /* Linux inv_mpu_ring.c inv_mpu6050_read_fifo: reset on FIFO_OFLOW, and already when only 3 frames
       of room are left ("to mitigate possible delay between reading fifo count and fifo data"): the
       chip drops its oldest bytes when full, and the frame alignment with them. */
    if ((status & BRIDGE_MPU6050_INT_FIFO_OFLOW) ||
        count >= BRIDGE_MPU6050_FIFO_BYTES - BRIDGE_MPU6050_FIFO_MARGIN_SAMPLES * BRIDGE_MPU6050_FIFO_SAMPLE_BYTES) {
        mpu->fifoOverflows++;
        *overflowed = true;
        return BridgeMpu6050ResetFifo(mpu) == BridgeMpu6050Ok ? 0 : -1;
    }
    /* A count that is not a multiple of 14 is a frame being written: read the whole frames, the
       partial one stays in the FIFO and completes (same function: nb = fifo_count / bytes_per_datum). */
    int n = count / BRIDGE_MPU6050_FIFO_SAMPLE_BYTES;
    if (n > maxRecords) {
        n = maxRecords;
    }
    for (int i = 0; i < n; i++) {
        uint8_t raw[BRIDGE_MPU6050_FIFO_SAMPLE_BYTES];
        if (ReadRegs(mpu, BRIDGE_MPU6050_REG_FIFO_R_W, raw, sizeof raw) != 0) {
            return -1;
        }
        BridgeImuRecord *r = &records[i];
        for (int k = 0; k < 3; k++) {
            r->accel[k] = Be16(&raw[2 * k]);
            r->gyro[k] = Be16(&raw[8 + 2 * k]);
            r->mag[k] = 0;
        }
        r->temp = Be16(&raw[6]);
    }
    return n;
}

void BridgeMpu6050Describe(const BridgeMpu6050 *mpu, BridgeHello *hello) {
    static const double gyroLsbPerDps[4] = {131.0, 65.5, 32.8, 16.4}; /* devices.md 1.3 */
    const int gyroCode = GyroCode(mpu->settings.gyroRangeDps);
    const int accelCode = AccelCode(mpu->settings.accelRangeG);
    memset(hello->chip, 0, sizeof hello->chip);
    memcpy(hello->chip, "MPU-6050", 8);
    hello->whoAmI = mpu->whoAmI;
    hello->gyroRangeDps = mpu->settings.gyroRangeDps;
    hello->accelRangeG = mpu->settings.accelRangeG;
    hello->magRangeUt = 0;
    hello->odrHz = mpu->odrHz;
    hello->gyroScale = (float)(DEG_TO_RAD / gyroLsbPerDps[gyroCode]);
    hello->accelScale = (float)(G0_M_S2 / (double)(16384 >> accelCode));
    hello->magScale = 0.0f;
    hello->tempScale = (float)(1.0 / 340.0); /* T = raw / 340 + 36.53 (devices.md 1.1) */
    hello->tempOffset = 36.53f;
    hello->flags |= BridgeHelloHasTemp;
}

uint16_t BridgeMpu6050PeriodUs(const BridgeMpu6050 *mpu) {
    return mpu->periodUs;
}

BridgeMpu6050Settings BridgeMpu6050GetSettings(const BridgeMpu6050 *mpu) {
    return mpu->settings;
}

float BridgeMpu6050OdrHz(const BridgeMpu6050 *mpu) {
    return mpu->odrHz;
}
