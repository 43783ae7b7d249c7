/**
 * @file virtual_board.c
 * @brief Host port of the firmware: the virtual dev board behind `emu:bridge`.
 *
 * The unmodified firmware core (bridge_app + bridge_mpu6050) reads an emulated MPU-6050 register
 * file (mpu6050_sim) through its injected bus functions and writes bridge frames into a
 * pseudo-terminal master (fd given with --fd); host commands are read from the same fd.
 * Physical signals come from the Python side (drivers/emul/serial_virtual_board.py) over pipes:
 *
 *   stdout (board -> Python): request  = u64 first_sample_time_us, u32 period_us, u32 count (LE)
 *   stdin  (Python -> board): response = count x 7 f64 LE (accel xyz m/s^2, gyro xyz rad/s, temp C),
 *                                        body frame, at the requested sample instants
 *
 * Time is virtual: the board's clock is the time of the last sample instant (plus --start-us and
 * --drift-ppm), so a run is deterministic; Python paces the responses in real time or not at all.
 * EOF on stdin stops the board.
 *
 * Options: --fd N  --start-us T  --drift-ppm P  --spf N  --chunk N  --axis A,B,C  --git HASH
 *          --tx-block 0|1 (1: wait when the pty is full; 0: drop the frame like a full USB buffer)
 *          --autostart 0|1
 */

#define _POSIX_C_SOURCE 200809L

#include "../src/bridge_app.h"
#include "mpu6050_sim.h"
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#ifdef __linux__
#include <signal.h>
#include <sys/prctl.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct {
    Mpu6050Sim sim;
    uint64_t simTimeUs; /* true time since boot */
    uint32_t startUs;
    double driftPpm;
    int fd;
    int txBlock;
    uint8_t axisMap[3];
    uint8_t tx[4096];
    size_t txLength;
} Board;

static uint32_t NowUs(void *handle) {
    const Board *b = handle;
    const double drift = (double)b->simTimeUs * b->driftPpm * 1e-6;
    return (uint32_t)(b->startUs + b->simTimeUs + (uint64_t)(int64_t)drift);
}

static void DelayMs(void *handle, uint32_t ms) {
    Board *b = handle;
    b->simTimeUs += 1000u * (uint64_t)ms; /* the chip samples nothing useful meanwhile */
}

static int32_t ReadRegs(void *handle, uint8_t reg, uint8_t *data, uint16_t length) {
    return Mpu6050SimRead(&((Board *)handle)->sim, reg, data, length);
}

static int32_t WriteRegs(void *handle, uint8_t reg, const uint8_t *data, uint16_t length) {
    return Mpu6050SimWrite(&((Board *)handle)->sim, reg, data, length);
}

/* The board's TX FIFO in front of the USB/pty link, like a CDC driver's: whole frames go in or are
   dropped (firmware counts them); the link drains it as fast as the host reads. */
static void Drain(Board *b, int block) {
    while (b->txLength > 0) {
        const ssize_t n = write(b->fd, b->tx, b->txLength);
        if (n > 0) {
            memmove(b->tx, b->tx + n, b->txLength - (size_t)n);
            b->txLength -= (size_t)n;
        } else if (n < 0 && errno == EINTR) {
            continue;
        } else if (n < 0 && errno == EAGAIN) {
            if (!block) return;
            struct pollfd p = {b->fd, POLLOUT, 0};
            if (poll(&p, 1, 100) > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL))) {
                b->txLength = 0; /* nobody on the other end of the cable: the bytes go nowhere */
                return;
            }
        } else {
            b->txLength = 0; /* master gone: the bytes go nowhere */
            return;
        }
    }
}

static bool Transmit(void *handle, const uint8_t *data, size_t length) {
    Board *b = handle;
    Drain(b, 0);
    if (length > sizeof b->tx - b->txLength) {
        if (!b->txBlock) {
            return false; /* TX FIFO full: the frame is dropped */
        }
        Drain(b, 1);
    }
    memcpy(b->tx + b->txLength, data, length);
    b->txLength += length;
    Drain(b, 0);
    return true;
}

static int ReadAll(int fd, void *buffer, size_t length) {
    uint8_t *p = buffer;
    while (length > 0) {
        const ssize_t n = read(fd, p, length);
        if (n == 0) return 0;
        if (n < 0) {
            if (errno == EINTR) continue;
            return 0;
        }
        p += n;
        length -= (size_t)n;
    }
    return 1;
}

static int WriteAll(int fd, const void *buffer, size_t length) {
    const uint8_t *p = buffer;
    while (length > 0) {
        const ssize_t n = write(fd, p, length);
        if (n <= 0) {
            if (n < 0 && errno == EINTR) continue;
            return 0;
        }
        p += n;
        length -= (size_t)n;
    }
    return 1;
}

static void PutU32(uint8_t *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static double GetF64(const uint8_t *p) {
    uint64_t bits = 0;
    for (int i = 7; i >= 0; i--) bits = (bits << 8) | p[i];
    double v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

static void ToSensor(const uint8_t map[3], const double body[3], double sensor[3]) {
    /* body[i] = sign_i * sensor[axis_i]  =>  sensor[axis_i] = sign_i * body[i] */
    for (int i = 0; i < 3; i++) {
        sensor[map[i] & 0x03] = (map[i] & 0x80) ? -body[i] : body[i];
    }
}

int main(int argc, char **argv) {
    static Board board;
    static BridgeApp app;
    BridgeAppSettings settings = bridgeAppDefaultSettings;
    unsigned chunk = 1;
    board.fd = -1;
    memcpy(board.axisMap, settings.axisMap, 3);
    for (int i = 1; i + 1 < argc; i += 2) {
        const char *k = argv[i];
        const char *v = argv[i + 1];
        if (!strcmp(k, "--fd")) board.fd = atoi(v);
        else if (!strcmp(k, "--start-us")) board.startUs = (uint32_t)strtoul(v, NULL, 0);
        else if (!strcmp(k, "--drift-ppm")) board.driftPpm = atof(v);
        else if (!strcmp(k, "--spf")) settings.samplesPerFrame = (uint8_t)atoi(v);
        else if (!strcmp(k, "--chunk")) chunk = (unsigned)atoi(v);
        else if (!strcmp(k, "--git")) settings.firmwareGit = v;
        else if (!strcmp(k, "--tx-block")) board.txBlock = atoi(v);
        else if (!strcmp(k, "--autostart")) settings.autoStart = atoi(v) != 0;
        else if (!strcmp(k, "--axis")) {
            unsigned a, b, c;
            if (sscanf(v, "%u,%u,%u", &a, &b, &c) != 3) {
                fprintf(stderr, "virtual_board: bad --axis %s\n", v);
                return 2;
            }
            board.axisMap[0] = (uint8_t)a;
            board.axisMap[1] = (uint8_t)b;
            board.axisMap[2] = (uint8_t)c;
        } else {
            fprintf(stderr, "virtual_board: unknown option %s\n", k);
            return 2;
        }
    }
    if (board.fd < 0 || chunk == 0 || chunk > 256) {
        fprintf(stderr, "virtual_board: --fd is required, --chunk 1..256\n");
        return 2;
    }
    memcpy(settings.axisMap, board.axisMap, 3);
#ifdef __linux__
    /* a board does not outlive its USB host: end with the process that started us (SIGKILLed
       recorders included) */
    (void)prctl(PR_SET_PDEATHSIG, SIGTERM);
#endif
    (void)fcntl(board.fd, F_SETFL, fcntl(board.fd, F_GETFL) | O_NONBLOCK);
    Mpu6050SimPowerUp(&board.sim);
    const BridgeImuContext context = {ReadRegs, WriteRegs, DelayMs, NowUs, &board};
    (void)BridgeAppInitialise(&app, &settings, &context, Transmit, &board);

    static uint8_t response[256 * 7 * 8];
    for (;;) {
        const uint32_t periodUs = Mpu6050SimPeriodUs(&board.sim);
        const uint64_t first = board.simTimeUs + periodUs;
        uint8_t request[16];
        for (int i = 0; i < 8; i++) request[i] = (uint8_t)(first >> (8 * i));
        PutU32(&request[8], periodUs);
        PutU32(&request[12], chunk);
        if (!WriteAll(STDOUT_FILENO, request, sizeof request) ||
            !ReadAll(STDIN_FILENO, response, (size_t)chunk * 56u)) {
            break; /* Python side closed: power off */
        }
        for (unsigned s = 0; s < chunk; s++) {
            const uint8_t *r = &response[s * 56u];
            double body[7], accel[3], gyro[3];
            for (int k = 0; k < 7; k++) body[k] = GetF64(&r[8 * k]);
            ToSensor(board.axisMap, &body[0], accel);
            ToSensor(board.axisMap, &body[3], gyro);
            const uint64_t planned = first + (uint64_t)s * periodUs;
            board.simTimeUs = planned;
            Mpu6050SimSample(&board.sim, accel, gyro, body[6]);
            uint8_t rx[256];
            ssize_t n;
            while ((n = read(board.fd, rx, sizeof rx)) > 0) {
                BridgeAppReceive(&app, rx, (size_t)n);
            }
            BridgeAppUpdate(&app);
            Drain(&board, 0);
            if (Mpu6050SimPeriodUs(&board.sim) != periodUs || board.simTimeUs != planned) {
                break; /* new rate or a delay: ask again for the instants that follow */
            }
        }
    }
    return 0;
}
