/**
 * @file bridge_app.c
 * @brief Firmware logic. Sample times: the last sample read from the FIFO is taken to be "now",
 * earlier ones one period apart; a batch is closed early whenever a sample does not follow its
 * predecessor within half a period (FIFO reset, TX drop), so every batch is uniformly spaced.
 */

#include "bridge_app.h"
#include "bridge_framing.h"
#include <string.h>

const BridgeAppSettings bridgeAppDefaultSettings = {
    .samplesPerFrame = 8,
    .statusPeriodUs = 1000000u,
    .autoStart = true,
    .firmwareGit = "unknown",
    .axisMap = {0, 1, 2},
};

#define FIRMWARE_VERSION_MAJOR 1
#define FIRMWARE_VERSION_MINOR 0
#define FIRMWARE_VERSION_PATCH 0

static uint32_t Now(const BridgeApp *app) {
    return app->context.nowUs(app->context.handle);
}

static bool Send(BridgeApp *app, size_t length) {
    if (length == 0 || !app->transmit(app->transmitHandle, app->wire, length)) {
        return false;
    }
    app->seq++;
    app->framesSent++;
    return true;
}

static void SendHello(BridgeApp *app) {
    BridgeHello hello;
    memset(&hello, 0, sizeof hello);
    hello.firmwareVersion[0] = FIRMWARE_VERSION_MAJOR;
    hello.firmwareVersion[1] = FIRMWARE_VERSION_MINOR;
    hello.firmwareVersion[2] = FIRMWARE_VERSION_PATCH;
    BridgeMpu6050Describe(&app->mpu, &hello);
    hello.flags = (uint8_t)((app->helloSent ? 0 : BridgeHelloBoot) |
                            (app->streaming ? BridgeHelloStreaming : 0) | BridgeHelloHasTemp);
    const char *git = app->settings.firmwareGit ? app->settings.firmwareGit : "";
    for (size_t i = 0; i < sizeof hello.firmwareGit && git[i] != '\0'; i++) {
        hello.firmwareGit[i] = git[i];
    }
    hello.samplesPerFrame = app->settings.samplesPerFrame;
    memcpy(hello.axisMap, app->settings.axisMap, 3);
    hello.magAxisMap[0] = 0;
    hello.magAxisMap[1] = 1;
    hello.magAxisMap[2] = 2;
    if (Send(app, BridgeFrameHello(&hello, app->seq, Now(app), app->wire))) {
        app->helloSent = true;
    }
}

BridgeStatus BridgeAppGetStatus(const BridgeApp *app) {
    BridgeStatus status;
    status.droppedSamples = app->droppedSamples;
    status.fifoOverflows = app->mpu.fifoOverflows;
    status.framesSent = app->framesSent;
    status.rxErrors = BridgeCommandReceiverErrors(&app->receiver);
    status.state = (uint8_t)(app->sensorError ? BridgeStateSensorError
                             : app->streaming ? BridgeStateStreaming : BridgeStateIdle);
    return status;
}

static void SendStatus(BridgeApp *app, uint32_t nowUs) {
    const BridgeStatus status = BridgeAppGetStatus(app);
    app->lastStatusUs = nowUs;
    (void)Send(app, BridgeFrameStatus(&status, app->seq, nowUs, app->wire));
}

static void SendReply(BridgeApp *app, const BridgeCommand *command, uint8_t result, float value) {
    const BridgeReply reply = {command->type, result, command->seq, value};
    (void)Send(app, BridgeFrameReply(&reply, app->seq, Now(app), app->wire));
}

static void FlushBatch(BridgeApp *app) {
    if (app->batch.count == 0) {
        return;
    }
    if (!Send(app, BridgeFrameImuBatch(&app->batch, app->seq, app->batchTimeUs, app->wire))) {
        app->droppedSamples += app->batch.count;
    }
    app->batch.count = 0;
}

static void StartStreaming(BridgeApp *app) {
    app->batch.count = 0;
    app->streaming = BridgeMpu6050ResetFifo(&app->mpu) == BridgeMpu6050Ok;
}

BridgeMpu6050Result BridgeAppInitialise(BridgeApp *app, const BridgeAppSettings *settings,
                                        const BridgeImuContext *context,
                                        BridgeTransmitFunction transmit, void *transmitHandle) {
    static const uint8_t sync = 0x00;
    memset(app, 0, sizeof *app);
    app->settings = *settings;
    if (app->settings.samplesPerFrame == 0 || app->settings.samplesPerFrame > BRIDGE_MAX_BATCH) {
        app->settings.samplesPerFrame = bridgeAppDefaultSettings.samplesPerFrame;
    }
    app->context = *context;
    app->transmit = transmit;
    app->transmitHandle = transmitHandle;
    BridgeCommandReceiverInitialise(&app->receiver);
    app->batch.hasTemp = true;
    (void)transmit(transmitHandle, &sync, 1);
    const BridgeMpu6050Result result = BridgeMpu6050Initialise(&app->mpu, context);
    app->sensorError = result != BridgeMpu6050Ok;
    if (!app->sensorError && settings->autoStart) {
        StartStreaming(app);
    }
    SendHello(app);
    app->lastStatusUs = Now(app);
    return result;
}

static void Execute(BridgeApp *app, const BridgeCommand *command) {
    if (command->result != BridgeReplyOk) {
        SendReply(app, command, command->result, 0.0f);
        return;
    }
    BridgeMpu6050Settings settings = BridgeMpu6050GetSettings(&app->mpu);
    switch (command->type) {
    case BridgeMsgRequestHello:
        SendReply(app, command, BridgeReplyOk, 0.0f);
        SendHello(app);
        return;
    case BridgeMsgStart:
        if (app->sensorError) {
            SendReply(app, command, BridgeReplySensorError, 0.0f);
            return;
        }
        if (!app->streaming) {
            StartStreaming(app);
        }
        SendReply(app, command, BridgeReplyOk, 0.0f);
        return;
    case BridgeMsgStop:
        FlushBatch(app);
        app->streaming = false;
        SendReply(app, command, BridgeReplyOk, 0.0f);
        return;
    case BridgeMsgSetOdr:
        settings.odrHz = command->odrHz;
        break;
    case BridgeMsgSetRanges:
        if (command->gyroRangeDps != 0) {
            settings.gyroRangeDps = command->gyroRangeDps;
        }
        if (command->accelRangeG != 0) {
            settings.accelRangeG = command->accelRangeG;
        }
        break;
    default:
        SendReply(app, command, BridgeReplyUnknownCommand, 0.0f);
        return;
    }
    FlushBatch(app); /* samples taken with the old scale go out first */
    const BridgeMpu6050Result result = BridgeMpu6050SetSettings(&app->mpu, &settings);
    if (result == BridgeMpu6050BadSetting) {
        SendReply(app, command, BridgeReplyBadValue, 0.0f);
        return;
    }
    app->sensorError = result != BridgeMpu6050Ok;
    app->batch.count = 0;
    SendReply(app, command, app->sensorError ? BridgeReplySensorError : BridgeReplyOk,
              command->type == BridgeMsgSetOdr ? BridgeMpu6050OdrHz(&app->mpu) : 0.0f);
    SendHello(app); /* new scale descriptor before the first sample that uses it */
}

void BridgeAppReceive(BridgeApp *app, const uint8_t *data, size_t length) {
    for (size_t i = 0; i < length; i++) {
        BridgeCommand command;
        if (BridgeCommandReceiverPush(&app->receiver, data[i], &command) == BridgeCommandReady) {
            Execute(app, &command);
        }
    }
}

void BridgeAppUpdate(BridgeApp *app) {
    if (app->streaming && !app->sensorError) {
        BridgeImuRecord records[BRIDGE_MAX_BATCH];
        bool overflowed;
        const int n = BridgeMpu6050ReadFifo(&app->mpu, records, BRIDGE_MAX_BATCH, &overflowed);
        const uint32_t nowUs = Now(app);
        const uint32_t periodUs = BridgeMpu6050PeriodUs(&app->mpu);
        if (n < 0) {
            app->sensorError = true;
            FlushBatch(app);
            SendStatus(app, nowUs);
            return;
        }
        if (overflowed) {
            FlushBatch(app);
            SendStatus(app, nowUs);
        }
        for (int i = 0; i < n; i++) {
            const uint32_t t = nowUs - (uint32_t)(n - 1 - i) * periodUs;
            if (app->batch.count > 0) {
                const uint32_t expected = app->batchTimeUs + app->batch.count * periodUs;
                const int32_t error = (int32_t)(t - expected);
                if (error > (int32_t)(periodUs / 2) || error < -(int32_t)(periodUs / 2)) {
                    FlushBatch(app);
                }
            }
            if (app->batch.count == 0) {
                app->batchTimeUs = t;
                app->batch.periodUs = (uint16_t)periodUs;
            }
            const BridgeImuRecord *r = &records[i];
            BridgeImuRecord *out = &app->batch.records[app->batch.count++];
            *out = *r;
            if (app->batch.count >= app->settings.samplesPerFrame) {
                FlushBatch(app);
            }
        }
    }
    const uint32_t nowUs = Now(app);
    if (app->streaming && (uint32_t)(nowUs - app->lastStatusUs) >= app->settings.statusPeriodUs) {
        SendStatus(app, nowUs);
    }
}
