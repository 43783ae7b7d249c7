/**
 * @file bridge_command.c
 * @brief Command receiver and parser.
 */

#include "bridge_command.h"
#include "bridge_framing.h"

void BridgeCommandReceiverInitialise(BridgeCommandReceiver *receiver) {
    receiver->length = 0;
    receiver->overflow = false;
    receiver->rxErrors = 0;
}

void BridgeCommandParse(const uint8_t *body, size_t length, BridgeCommand *command) {
    const size_t payload = length - BRIDGE_HEADER_BYTES;
    const uint8_t *p = &body[BRIDGE_HEADER_BYTES];
    command->type = body[1];
    command->seq = BridgeGetU16(&body[2]);
    command->odrHz = 0;
    command->gyroRangeDps = 0;
    command->accelRangeG = 0;
    command->result = BridgeReplyOk;
    switch (command->type) {
    case BridgeMsgRequestHello:
    case BridgeMsgStart:
    case BridgeMsgStop:
        if (payload != 0) {
            command->result = BridgeReplyBadLength;
        }
        break;
    case BridgeMsgSetOdr:
        if (payload != 2) {
            command->result = BridgeReplyBadLength;
        } else {
            command->odrHz = BridgeGetU16(p);
        }
        break;
    case BridgeMsgSetRanges:
        if (payload != 4) {
            command->result = BridgeReplyBadLength;
        } else {
            command->gyroRangeDps = BridgeGetU16(p);
            command->accelRangeG = BridgeGetU16(&p[2]);
        }
        break;
    default:
        command->result = BridgeReplyUnknownCommand;
        break;
    }
}

BridgeCommandStatus BridgeCommandReceiverPush(BridgeCommandReceiver *receiver, uint8_t byte,
                                              BridgeCommand *command) {
    if (byte != 0x00) {
        if (receiver->length < sizeof receiver->buffer) {
            receiver->buffer[receiver->length++] = byte;
        } else {
            receiver->overflow = true;
        }
        return BridgeCommandPending;
    }
    const size_t length = receiver->length;
    const bool overflow = receiver->overflow;
    receiver->length = 0;
    receiver->overflow = false;
    if (length == 0) {
        return BridgeCommandPending; /* lone delimiter: sync byte */
    }
    uint8_t body[BRIDGE_MAX_FRAME_BYTES];
    size_t bodyLength;
    if (overflow || !BridgeFrameOpen(receiver->buffer, length, body, &bodyLength)) {
        receiver->rxErrors++;
        return BridgeCommandRejected;
    }
    BridgeCommandParse(body, bodyLength, command);
    return BridgeCommandReady;
}

uint16_t BridgeCommandReceiverErrors(const BridgeCommandReceiver *receiver) {
    return receiver->rxErrors;
}
