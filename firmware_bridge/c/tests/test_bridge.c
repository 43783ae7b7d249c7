/**
 * @file test_bridge.c
 * @brief Host unit tests of the firmware core (plain asserts). Usage: test_bridge VECTORS.json
 *
 * The frame vectors are built here from the same fields as in firmware_bridge/gen_vectors.py and
 * compared byte for byte with the JSON that the Python tests check too.
 */

#undef NDEBUG
#include "../host/mpu6050_sim.h"
#include "../src/bridge_app.h"
#include "../src/bridge_framing.h"
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *json;

/* ------------------------------------------------------------------ tiny JSON field lookup */

/* Hex string of `key` in the object whose "name" is `name`; returns the number of bytes. */
static size_t VectorBytes(const char *name, const char *key, uint8_t *out, size_t capacity) {
    char pattern[96];
    snprintf(pattern, sizeof pattern, "\"name\": \"%s\"", name);
    const char *p = strstr(json, pattern);
    assert(p != NULL && "vector name not found");
    snprintf(pattern, sizeof pattern, "\"%s\": \"", key);
    p = strstr(p, pattern);
    assert(p != NULL && "vector key not found");
    p += strlen(pattern);
    size_t n = 0;
    while (*p != '"') {
        unsigned byte;
        assert(sscanf(p, "%2x", &byte) == 1);
        assert(n < capacity);
        out[n++] = (uint8_t)byte;
        p += 2;
    }
    return n;
}

static void ExpectFrame(const char *name, const uint8_t *wire, size_t length) {
    uint8_t expected[BRIDGE_WIRE_BYTES];
    const size_t n = VectorBytes(name, "frame_hex", expected, sizeof expected);
    if (n != length || memcmp(expected, wire, n) != 0) {
        fprintf(stderr, "vector %s: C frame differs from the shared vector\n", name);
        assert(0);
    }
}

/* ------------------------------------------------------------------------- framing tests */

static void TestCrc(void) {
    assert(BridgeCrc32((const uint8_t *)"123456789", 9) == 0xCBF43926u);
    assert(BridgeCrc32(NULL, 0) == 0x00000000u);
}

static void TestCobsVectors(void) {
    static const char *names[] = {"empty", "one_zero", "two_zeros", "zero_inside", "no_zero",
                                  "trailing_zeros", "run_254", "zero_then_254", "run_255",
                                  "run_254_zero", "run_253_zero_one"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        uint8_t input[300], encoded[300], out[300], back[300];
        const size_t n = VectorBytes(names[i], "input_hex", input, sizeof input);
        const size_t m = VectorBytes(names[i], "encoded_hex", encoded, sizeof encoded);
        const size_t k = BridgeCobsEncode(input, n, out);
        assert(k == m && memcmp(out, encoded, m) == 0);
        assert(k <= n + 1 + n / 254);
        size_t d;
        assert(BridgeCobsDecode(encoded, m, back, sizeof back, &d));
        assert(d == n && memcmp(back, input, n) == 0);
    }
    /* malformed input */
    size_t d;
    uint8_t out[8];
    const uint8_t shortCode[] = {0x05, 0x11, 0x22};
    const uint8_t zero[] = {0x02, 0x00};
    assert(!BridgeCobsDecode(shortCode, sizeof shortCode, out, sizeof out, &d));
    assert(!BridgeCobsDecode(zero, sizeof zero, out, sizeof out, &d));
}

static BridgeHello VectorHello(void) {
    BridgeHello h;
    memset(&h, 0, sizeof h);
    h.firmwareVersion[0] = 1;
    h.flags = BridgeHelloBoot | BridgeHelloStreaming | BridgeHelloHasTemp;
    memcpy(h.chip, "MPU-6050", 8);
    memcpy(h.firmwareGit, "0123abcd", 8);
    h.whoAmI = 0x68;
    h.samplesPerFrame = 8;
    h.gyroRangeDps = 2000;
    h.accelRangeG = 8;
    h.odrHz = 200.0f;
    h.gyroScale = 0.0010642250999808311f;
    h.accelScale = 0.002394201699644327f;
    h.tempScale = 0.0029411765281111f;
    h.tempOffset = 36.529998779296875f;
    h.axisMap[0] = 1;
    h.axisMap[1] = 0x80;
    h.axisMap[2] = 2;
    h.magAxisMap[1] = 1;
    h.magAxisMap[2] = 2;
    return h;
}

static void SetRecord(BridgeImuRecord *r, int16_t ax, int16_t ay, int16_t az, int16_t gx, int16_t gy,
                      int16_t gz, int16_t temp) {
    memset(r, 0, sizeof *r);
    r->accel[0] = ax; r->accel[1] = ay; r->accel[2] = az;
    r->gyro[0] = gx; r->gyro[1] = gy; r->gyro[2] = gz;
    r->temp = temp;
}

static void TestFrameVectors(void) {
    static uint8_t wire[BRIDGE_WIRE_BYTES];
    static BridgeImuBatch batch;
    const BridgeHello hello = VectorHello();
    ExpectFrame("hello_boot", wire, BridgeFrameHello(&hello, 0, 0, wire));

    memset(&batch, 0, sizeof batch);
    batch.periodUs = 5000;
    batch.hasTemp = true;
    batch.count = 3;
    SetRecord(&batch.records[0], 0, -1, 4096, 16, -16, 0, -3400);
    SetRecord(&batch.records[1], 32767, -32768, 256, 1, 2, 3, 0);
    SetRecord(&batch.records[2], -256, 255, 4095, -1000, 1000, -2, 1234);
    ExpectFrame("imu_batch_temp", wire, BridgeFrameImuBatch(&batch, 1, 1000000u, wire));

    memset(&batch, 0, sizeof batch);
    batch.periodUs = 5000;
    batch.count = 1;
    SetRecord(&batch.records[0], 1, 2, 3, 4, 5, 6, 0);
    ExpectFrame("imu_batch_before_wrap", wire, BridgeFrameImuBatch(&batch, 0xFFFF, 0xFFFFF000u, wire));
    SetRecord(&batch.records[0], 7, 8, 9, 10, 11, 12, 0);
    ExpectFrame("imu_batch_after_wrap", wire, BridgeFrameImuBatch(&batch, 0, 904u, wire));

    memset(&batch, 0, sizeof batch);
    batch.periodUs = 257;
    batch.hasTemp = true;
    batch.count = 18;
    for (int i = 0; i < 18; i++) {
        SetRecord(&batch.records[i], 257, -257, 258, 0x7F7F, -0x7F7F, 511, 0x0102);
    }
    const size_t n = BridgeFrameImuBatch(&batch, 0x0101, 0x01010101u, wire);
    assert(wire[0] == 0xFF); /* a full 254-byte block */
    ExpectFrame("imu_batch_cobs_254", wire, n);

    const BridgeStatus status = {12, 1, 3456, 2, BridgeStateStreaming};
    ExpectFrame("status", wire, BridgeFrameStatus(&status, 7, 2000000u, wire));
    const BridgeReply reply = {BridgeMsgSetOdr, BridgeReplyOk, 5, 200.0f};
    ExpectFrame("reply_set_odr", wire, BridgeFrameReply(&reply, 8, 2005000u, wire));

    BridgeCommand c = {BridgeMsgRequestHello, 1, 0, 0, 0, 0};
    ExpectFrame("cmd_request_hello", wire, BridgeFrameCommand(&c, wire));
    c.type = BridgeMsgStart; c.seq = 2;
    ExpectFrame("cmd_start", wire, BridgeFrameCommand(&c, wire));
    c.type = BridgeMsgStop; c.seq = 3;
    ExpectFrame("cmd_stop", wire, BridgeFrameCommand(&c, wire));
    c.type = BridgeMsgSetOdr; c.seq = 4; c.odrHz = 100;
    ExpectFrame("cmd_set_odr", wire, BridgeFrameCommand(&c, wire));
    c.type = BridgeMsgSetRanges; c.seq = 5; c.gyroRangeDps = 1000; c.accelRangeG = 4;
    ExpectFrame("cmd_set_ranges", wire, BridgeFrameCommand(&c, wire));
}

static void TestCommandReceiver(void) {
    BridgeCommandReceiver rx;
    BridgeCommand c;
    uint8_t wire[BRIDGE_WIRE_BYTES];
    BridgeCommandReceiverInitialise(&rx);
    /* garbage, then a frame with a flipped bit, then a good SET_RANGES: only it is accepted */
    const uint8_t garbage[] = {0x37, 0x99, 0x00};
    int ready = 0;
    for (size_t i = 0; i < sizeof garbage; i++) {
        assert(BridgeCommandReceiverPush(&rx, garbage[i], &c) != BridgeCommandReady);
    }
    size_t n = VectorBytes("cmd_set_ranges", "frame_hex", wire, sizeof wire);
    wire[3] ^= 0x10;
    for (size_t i = 0; i < n; i++) {
        assert(BridgeCommandReceiverPush(&rx, wire[i], &c) != BridgeCommandReady);
    }
    wire[3] ^= 0x10;
    for (size_t i = 0; i < n; i++) {
        ready += BridgeCommandReceiverPush(&rx, wire[i], &c) == BridgeCommandReady;
    }
    assert(ready == 1 && c.type == BridgeMsgSetRanges && c.seq == 5);
    assert(c.gyroRangeDps == 1000 && c.accelRangeG == 4 && c.result == BridgeReplyOk);
    assert(BridgeCommandReceiverErrors(&rx) == 2);
    /* SET_ODR with a missing payload byte: valid CRC, so it is answered with BadLength */
    uint8_t body[BRIDGE_MAX_FRAME_BYTES];
    BridgeFramePutHeader(body, BridgeMsgSetOdr, 9, 0);
    body[BRIDGE_HEADER_BYTES] = 100;
    n = BridgeFrameSeal(body, BRIDGE_HEADER_BYTES + 1, wire);
    for (size_t i = 0; i < n; i++) {
        (void)BridgeCommandReceiverPush(&rx, wire[i], &c);
    }
    assert(c.type == BridgeMsgSetOdr && c.result == BridgeReplyBadLength);
    /* an over-long run without delimiter is rejected once, then the next frame is fine */
    for (int i = 0; i < 2000; i++) {
        (void)BridgeCommandReceiverPush(&rx, 0x55, &c);
    }
    assert(BridgeCommandReceiverPush(&rx, 0x00, &c) == BridgeCommandRejected);
    n = VectorBytes("cmd_stop", "frame_hex", wire, sizeof wire);
    ready = 0;
    for (size_t i = 0; i < n; i++) {
        ready += BridgeCommandReceiverPush(&rx, wire[i], &c) == BridgeCommandReady;
    }
    assert(ready == 1 && c.type == BridgeMsgStop);
}

/* ---------------------------------------------------------- firmware against the MPU model */

typedef struct {
    Mpu6050Sim sim;
    uint32_t nowUs;
    uint8_t out[65536];
    size_t outLength;
    bool full;
} TestBoard;

static int32_t TRead(void *h, uint8_t reg, uint8_t *d, uint16_t n) { return Mpu6050SimRead(&((TestBoard *)h)->sim, reg, d, n); }
static int32_t TWrite(void *h, uint8_t reg, const uint8_t *d, uint16_t n) { return Mpu6050SimWrite(&((TestBoard *)h)->sim, reg, d, n); }
static void TDelay(void *h, uint32_t ms) { ((TestBoard *)h)->nowUs += 1000u * ms; }
static uint32_t TNow(void *h) { return ((TestBoard *)h)->nowUs; }
static bool TTransmit(void *h, const uint8_t *d, size_t n) {
    TestBoard *b = h;
    if (b->full || b->outLength + n > sizeof b->out) return false;
    memcpy(&b->out[b->outLength], d, n);
    b->outLength += n;
    return true;
}

typedef struct {
    uint8_t body[BRIDGE_MAX_FRAME_BYTES];
    size_t length;
} Opened;

/* Splits the captured bytes into frames; returns how many were opened into frames[]. */
static int OpenAll(const TestBoard *b, Opened *frames, int max) {
    int count = 0;
    size_t start = 0;
    for (size_t i = 0; i < b->outLength; i++) {
        if (b->out[i] != 0) continue;
        if (i > start) {
            assert(count < max);
            assert(BridgeFrameOpen(&b->out[start], i - start, frames[count].body, &frames[count].length));
            count++;
        }
        start = i + 1;
    }
    return count;
}

static void Step(TestBoard *b, BridgeApp *app, int samples, bool update) {
    const double accel[3] = {0.0, 0.0, 9.80665};
    const double gyro[3] = {1.0, -0.5, 0.0};
    for (int i = 0; i < samples; i++) {
        b->nowUs += Mpu6050SimPeriodUs(&b->sim);
        Mpu6050SimSample(&b->sim, accel, gyro, 25.0);
        if (update) BridgeAppUpdate(app);
    }
}

static void SendCommand(BridgeApp *app, BridgeCommand c) {
    uint8_t wire[BRIDGE_WIRE_BYTES];
    BridgeAppReceive(app, wire, BridgeFrameCommand(&c, wire));
}

static void TestFirmwareOnModel(void) {
    static TestBoard b;
    static BridgeApp app;
    static Opened f[64];
    Mpu6050SimPowerUp(&b.sim);
    assert(b.sim.regs[0x6B] == 0x40 && b.sim.regs[0x75] == 0x68);
    const BridgeImuContext ctx = {TRead, TWrite, TDelay, TNow, &b};
    assert(BridgeAppInitialise(&app, &bridgeAppDefaultSettings, &ctx, TTransmit, &b) == BridgeMpu6050Ok);
    assert(b.out[0] == 0x00); /* boot delimiter */
    assert(Mpu6050SimPeriodUs(&b.sim) == 5000);
    int n = OpenAll(&b, f, 64);
    assert(n == 1 && f[0].body[1] == BridgeMsgHello);
    const uint8_t *hello = &f[0].body[BRIDGE_HEADER_BYTES];
    assert(hello[3] & BridgeHelloBoot && memcmp(&hello[4], "MPU-6050", 8) == 0 && hello[28] == 0x68);
    assert(BridgeGetU16(&hello[30]) == 2000 && BridgeGetU16(&hello[32]) == 8);
    assert(BridgeGetF32(&hello[36]) == 200.0f);

    /* 16 samples -> two batches of 8, 5 ms apart, sample times = time of the FIFO read */
    b.outLength = 0;
    const uint32_t t0 = b.nowUs + 5000;
    Step(&b, &app, 16, true);
    n = OpenAll(&b, f, 64);
    assert(n == 2 && f[0].body[1] == BridgeMsgImuBatch && f[1].body[1] == BridgeMsgImuBatch);
    assert(BridgeGetU32(&f[0].body[4]) == t0 && BridgeGetU32(&f[1].body[4]) == t0 + 40000);
    assert(BridgeGetU16(&f[0].body[2]) + 1 == BridgeGetU16(&f[1].body[2]));
    const uint8_t *p = &f[0].body[BRIDGE_HEADER_BYTES];
    assert(p[0] == 8 && p[1] == BridgeBatchHasTemp && BridgeGetU16(&p[2]) == 5000);
    assert((int16_t)BridgeGetU16(&p[4 + 4]) == 4096);                       /* az = 1 g at 8 g */
    assert((int16_t)BridgeGetU16(&p[4 + 6]) == (int16_t)lround(57.29577951308232 * 16.4));
    assert((int16_t)BridgeGetU16(&p[4 + 8]) == (int16_t)lround(-0.5 * 57.29577951308232 * 16.4));
    assert((int16_t)BridgeGetU16(&p[4 + 12]) == (int16_t)lround((25.0 - 36.53) * 340.0));

    /* SET_RANGES 500 dps: REPLY ok, then HELLO with the new range, then counts at 65.5 LSB/dps */
    b.outLength = 0;
    SendCommand(&app, (BridgeCommand){BridgeMsgSetRanges, 42, 0, 500, 0, 0});
    Step(&b, &app, 8, true);
    n = OpenAll(&b, f, 64);
    assert(n == 3 && f[0].body[1] == BridgeMsgReply && f[1].body[1] == BridgeMsgHello);
    assert(f[0].body[BRIDGE_HEADER_BYTES] == BridgeMsgSetRanges && f[0].body[BRIDGE_HEADER_BYTES + 1] == BridgeReplyOk);
    assert(BridgeGetU16(&f[0].body[BRIDGE_HEADER_BYTES + 2]) == 42);
    assert(BridgeGetU16(&f[1].body[BRIDGE_HEADER_BYTES + 30]) == 500);
    assert(!(f[1].body[BRIDGE_HEADER_BYTES + 3] & BridgeHelloBoot));
    p = &f[2].body[BRIDGE_HEADER_BYTES];
    assert((int16_t)BridgeGetU16(&p[4 + 6]) == (int16_t)lround(57.29577951308232 * 65.5));

    /* bad values and unknown commands are answered, not executed */
    b.outLength = 0;
    SendCommand(&app, (BridgeCommand){BridgeMsgSetRanges, 43, 0, 300, 0, 0});
    SendCommand(&app, (BridgeCommand){BridgeMsgSetOdr, 44, 1001, 0, 0, 0});
    uint8_t body[BRIDGE_MAX_FRAME_BYTES], wire[BRIDGE_WIRE_BYTES];
    BridgeFramePutHeader(body, 0x7E, 45, 0);
    BridgeAppReceive(&app, wire, BridgeFrameSeal(body, BRIDGE_HEADER_BYTES, wire));
    n = OpenAll(&b, f, 64);
    assert(n == 3);
    assert(f[0].body[BRIDGE_HEADER_BYTES + 1] == BridgeReplyBadValue);
    assert(f[1].body[BRIDGE_HEADER_BYTES + 1] == BridgeReplyBadValue);
    assert(f[2].body[BRIDGE_HEADER_BYTES] == 0x7E && f[2].body[BRIDGE_HEADER_BYTES + 1] == BridgeReplyUnknownCommand);

    /* SET_ODR 100 Hz: applied value in the reply, period 10 ms */
    b.outLength = 0;
    SendCommand(&app, (BridgeCommand){BridgeMsgSetOdr, 46, 100, 0, 0, 0});
    n = OpenAll(&b, f, 64);
    assert(n == 2 && BridgeGetF32(&f[0].body[BRIDGE_HEADER_BYTES + 4]) == 100.0f);
    assert(Mpu6050SimPeriodUs(&b.sim) == 10000);

    /* FIFO overflow: 100 samples without reading (73 fit); the firmware resets the FIFO, sends
       STATUS with the overflow, and the next batch starts after the gap */
    b.outLength = 0;
    Step(&b, &app, 100, false);
    assert(b.sim.fifoCount == 1024 && (b.sim.regs[0x3A] & 0x10));
    Step(&b, &app, 9, true);
    n = OpenAll(&b, f, 64);
    assert(n == 2 && f[0].body[1] == BridgeMsgStatus && f[1].body[1] == BridgeMsgImuBatch);
    assert(BridgeGetU32(&f[0].body[BRIDGE_HEADER_BYTES + 4]) == 1);
    assert(BridgeAppGetStatus(&app).fifoOverflows == 1);

    /* TX buffer full: the batch is dropped and counted */
    b.full = true;
    Step(&b, &app, 8, true);
    b.full = false;
    assert(BridgeAppGetStatus(&app).droppedSamples == 8);

    /* STOP: no more batches; START again streams */
    b.outLength = 0;
    SendCommand(&app, (BridgeCommand){BridgeMsgStop, 47, 0, 0, 0, 0});
    Step(&b, &app, 20, true);
    n = OpenAll(&b, f, 64);
    assert(n == 1 && f[0].body[1] == BridgeMsgReply);
    SendCommand(&app, (BridgeCommand){BridgeMsgStart, 48, 0, 0, 0, 0});
    Step(&b, &app, 8, true);
    n = OpenAll(&b, f, 64);
    assert(n == 3 && f[2].body[1] == BridgeMsgImuBatch);
}

/* One 14-byte FIFO frame (accel, temp, gyro; s16 BE) with the values 100 k + 1 .. 100 k + 7, bytes
   [from, to) written to FIFO_R_W as the chip would (a partial frame is one the chip is still writing). */
static void PushFrame(TestBoard *b, int k, int from, int to) {
    uint8_t raw[14];
    for (int i = 0; i < 7; i++) {
        const uint16_t v = (uint16_t)(100 * k + i + 1);
        raw[2 * i] = (uint8_t)(v >> 8);
        raw[2 * i + 1] = (uint8_t)(v & 0xFFu);
    }
    for (int i = from; i < to; i++) {
        Mpu6050SimWrite(&b->sim, 0x74, &raw[i], 1);
    }
}

static void TestMpuFifoFrames(void) {
    static TestBoard b;
    static BridgeApp app;
    static BridgeImuRecord r[80];
    bool of = false;
    Mpu6050SimPowerUp(&b.sim);
    const BridgeImuContext ctx = {TRead, TWrite, TDelay, TNow, &b};
    assert(BridgeAppInitialise(&app, &bridgeAppDefaultSettings, &ctx, TTransmit, &b) == BridgeMpu6050Ok);
    BridgeMpu6050 *mpu = &app.mpu;
    assert(BridgeMpu6050ResetFifo(mpu) == BridgeMpu6050Ok && b.sim.fifoCount == 0);

    /* a count of 2 frames + 6 bytes: the 2 whole frames are read, the partial one waits (no reset) */
    PushFrame(&b, 1, 0, 14);
    PushFrame(&b, 2, 0, 14);
    PushFrame(&b, 3, 0, 6);
    assert(b.sim.fifoCount == 34);
    int n = BridgeMpu6050ReadFifo(mpu, r, 80, &of);
    assert(n == 2 && !of && b.sim.fifoCount == 6 && mpu->fifoOverflows == 0);
    assert(r[0].accel[0] == 101 && r[0].accel[2] == 103 && r[0].temp == 104 && r[0].gyro[0] == 105);
    assert(r[0].gyro[2] == 107 && r[1].accel[0] == 201 && r[1].gyro[2] == 207);
    /* the rest of that frame arrives: it is read whole, still aligned */
    PushFrame(&b, 3, 6, 14);
    n = BridgeMpu6050ReadFifo(mpu, r, 80, &of);
    assert(n == 1 && !of && b.sim.fifoCount == 0);
    assert(r[0].accel[0] == 301 && r[0].temp == 304 && r[0].gyro[0] == 305 && r[0].gyro[2] == 307);

    /* the kernel's margin: 70 frames (980 B) are read; 71 (994 B >= 1024 - 3 x 14) reset the FIFO */
    for (int k = 0; k < 70; k++) PushFrame(&b, k, 0, 14);
    n = BridgeMpu6050ReadFifo(mpu, r, 80, &of);
    assert(n == 70 && !of && r[69].accel[0] == 100 * 69 + 1 && r[69].gyro[2] == 100 * 69 + 7);
    for (int k = 0; k < 71; k++) PushFrame(&b, k, 0, 14);
    assert(b.sim.fifoCount == 994 && !(b.sim.regs[0x3A] & 0x10));
    n = BridgeMpu6050ReadFifo(mpu, r, 80, &of);
    assert(n == 0 && of && b.sim.fifoCount == 0 && mpu->fifoOverflows == 1);
}

static int32_t DeadRead(void *h, uint8_t reg, uint8_t *d, uint16_t n) {
    (void)h; (void)reg;
    memset(d, 0xFF, n); /* open-drain bus with nothing attached reads 0xFF */
    return 0;
}

static void TestNoChip(void) {
    static TestBoard b;
    static BridgeApp app;
    static Opened f[8];
    const BridgeImuContext ctx = {DeadRead, TWrite, TDelay, TNow, &b};
    assert(BridgeAppInitialise(&app, &bridgeAppDefaultSettings, &ctx, TTransmit, &b) == BridgeMpu6050WrongChip);
    assert(BridgeAppGetStatus(&app).state == BridgeStateSensorError);
    b.outLength = 0;
    SendCommand(&app, (BridgeCommand){BridgeMsgStart, 1, 0, 0, 0, 0});
    assert(OpenAll(&b, f, 8) == 1 && f[0].body[BRIDGE_HEADER_BYTES + 1] == BridgeReplySensorError);
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTORS.json\n", argv[0]);
        return 2;
    }
    FILE *file = fopen(argv[1], "rb");
    if (file == NULL) {
        fprintf(stderr, "%s: cannot open\n", argv[1]);
        return 2;
    }
    static char buffer[1 << 20];
    const size_t n = fread(buffer, 1, sizeof buffer - 1, file);
    fclose(file);
    buffer[n] = '\0';
    json = buffer;
    TestCrc();
    TestCobsVectors();
    TestFrameVectors();
    TestCommandReceiver();
    TestFirmwareOnModel();
    TestMpuFifoFrames();
    TestNoChip();
    printf("test_bridge: all C tests passed (vectors: %s)\n", argv[1]);
    return 0;
}
