/**
 * @file main.c
 * @brief Raspberry Pi Pico port: MPU-6050 on I2C0 (GP4 = SDA, GP5 = SCL, 400 kHz, address 0x68),
 * bridge frames over USB CDC. Builds only with the pico-sdk (see CMakeLists.txt); not part of the
 * host tests. Everything except the four bus functions and the transmit function is the portable
 * core in ../../src.
 */

#include "../../src/bridge_app.h"
#include "hardware/i2c.h"
#include "pico/stdlib.h"
#include "tusb.h"
#include <string.h>

#define IMU_I2C i2c0
#define IMU_SDA_PIN 4
#define IMU_SCL_PIN 5
#define IMU_ADDRESS 0x68
#define IMU_I2C_HZ 400000u
#define I2C_TIMEOUT_US 5000u

static int32_t ReadRegs(void *handle, uint8_t reg, uint8_t *data, uint16_t length) {
    (void)handle;
    if (i2c_write_timeout_us(IMU_I2C, IMU_ADDRESS, &reg, 1, true, I2C_TIMEOUT_US) != 1) {
        return -1; /* NACK or timeout */
    }
    return i2c_read_timeout_us(IMU_I2C, IMU_ADDRESS, data, length, false,
                               I2C_TIMEOUT_US * (1u + length / 16u)) == length ? 0 : -1;
}

static int32_t WriteRegs(void *handle, uint8_t reg, const uint8_t *data, uint16_t length) {
    uint8_t buffer[33];
    (void)handle;
    if (length > sizeof buffer - 1) {
        return -1;
    }
    buffer[0] = reg;
    memcpy(&buffer[1], data, length);
    return i2c_write_timeout_us(IMU_I2C, IMU_ADDRESS, buffer, length + 1u, false, I2C_TIMEOUT_US) ==
                   (int)(length + 1u) ? 0 : -1;
}

static void DelayMs(void *handle, uint32_t ms) {
    (void)handle;
    sleep_ms(ms);
}

static uint32_t NowUs(void *handle) {
    (void)handle;
    return time_us_32();
}

/* Whole frame or nothing: a frame that does not fit the CDC TX FIFO is dropped (and counted by the
   firmware) rather than split, so the host never sees half a frame glued to the next one. */
static bool Transmit(void *handle, const uint8_t *data, size_t length) {
    (void)handle;
    if (!tud_cdc_connected() || tud_cdc_write_available() < length) {
        return false;
    }
    tud_cdc_write(data, (uint32_t)length);
    tud_cdc_write_flush();
    return true;
}

int main(void) {
    static BridgeApp app;
    stdio_init_all(); /* brings up the USB device stack (pico_stdio_usb); stdio itself is unused */
    i2c_init(IMU_I2C, IMU_I2C_HZ);
    gpio_set_function(IMU_SDA_PIN, GPIO_FUNC_I2C);
    gpio_set_function(IMU_SCL_PIN, GPIO_FUNC_I2C);
    gpio_pull_up(IMU_SDA_PIN);
    gpio_pull_up(IMU_SCL_PIN);

    BridgeAppSettings settings = bridgeAppDefaultSettings;
    settings.firmwareGit = GYROCAL_BRIDGE_GIT;
    const BridgeImuContext context = {ReadRegs, WriteRegs, DelayMs, NowUs, NULL};
    (void)BridgeAppInitialise(&app, &settings, &context, Transmit, NULL);
    for (;;) {
        uint8_t rx[64];
        while (tud_cdc_available()) {
            const uint32_t n = tud_cdc_read(rx, sizeof rx);
            BridgeAppReceive(&app, rx, n);
        }
        BridgeAppUpdate(&app);
        sleep_us(500); /* FIFO holds 73 samples: polling at 2 kHz is far more than enough */
    }
}
