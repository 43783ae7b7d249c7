/**
 * @file bridge_command.h
 * @brief Receiver for host -> device command frames: collects bytes up to each 0x00 delimiter,
 * checks COBS, CRC and version, and parses the command. A damaged frame costs only itself.
 */

#ifndef BRIDGE_COMMAND_H
#define BRIDGE_COMMAND_H

#include "bridge_frame.h"

/** @brief Outcome of feeding one byte. */
typedef enum {
    BridgeCommandPending,  /* need more bytes */
    BridgeCommandReady,    /* *command filled (check command->result) */
    BridgeCommandRejected, /* a frame was dropped (COBS, CRC, version, over-long); rxErrors++ */
} BridgeCommandStatus;

/** @brief Receiver state. All members are private. */
typedef struct {
    uint8_t buffer[BRIDGE_MAX_ENCODED_BYTES];
    size_t length;
    bool overflow;
    uint16_t rxErrors;
} BridgeCommandReceiver;

/**
 * @brief Initialises the receiver (first bytes up to a delimiter are treated as a frame; a partial
 * frame fails its CRC and is counted, which is harmless).
 * @param receiver Receiver.
 */
void BridgeCommandReceiverInitialise(BridgeCommandReceiver *receiver);

/**
 * @brief Feeds one received byte.
 * @param receiver Receiver.
 * @param byte Byte from the host link.
 * @param command Receives the command when BridgeCommandReady is returned.
 * @return Status.
 */
BridgeCommandStatus BridgeCommandReceiverPush(BridgeCommandReceiver *receiver, uint8_t byte,
                                              BridgeCommand *command);

/**
 * @brief Parses one opened frame body (header + payload) as a command.
 * @param body Header + payload.
 * @param length Bytes.
 * @param command Receives the command; result is BadLength or UnknownCommand when not parsable.
 */
void BridgeCommandParse(const uint8_t *body, size_t length, BridgeCommand *command);

/**
 * @brief Number of rejected frames since initialisation.
 * @param receiver Receiver.
 * @return Count.
 */
uint16_t BridgeCommandReceiverErrors(const BridgeCommandReceiver *receiver);

#endif
