"""Feetech SCS/STS protocol (STS3215 of the SO-100 arm, SCS0009): packets with an inverted-sum checksum.

Packet: FF FF | ID | LEN | INST | PARAMS... | CHK, LEN = parameters + 2, CHK = ~(ID + LEN + INST + PARAMS)
& 0xFF. A status packet puts the servo's error byte where the instruction goes. Addresses and lengths
are one byte each; multi-byte registers are little-endian on STS, big-endian on SCS (the model says).
"""

from __future__ import annotations

from .codec import ChecksumError, Codec, Instruction, InstructionKind, Reply, fitting

BROADCAST_ID = 0xFE
INST_PING, INST_READ, INST_WRITE, INST_SYNC_WRITE = 0x01, 0x02, 0x03, 0x83
_KINDS = {INST_PING: InstructionKind.PING, INST_READ: InstructionKind.READ, INST_WRITE: InstructionKind.WRITE,
          INST_SYNC_WRITE: InstructionKind.SYNC_WRITE}


def checksum(body: bytes) -> int:
    """Inverted low byte of the sum of id, length, instruction/error and parameters."""
    return ~sum(body) & 0xFF


def packet(servo_id: int, code: int, params: bytes = b"") -> bytes:
    """A complete packet: header, id, length, instruction (or error), parameters, checksum."""
    body = bytes([servo_id, len(params) + 2, code]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum(body)])


def split_packet(buf: bytes) -> tuple[tuple[int, int, bytes] | None, int]:
    """((id, instruction or error, parameters), consumed) from the front of `buf`.

    (None, n > 0): drop n junk bytes; (None, 0): incomplete; ChecksumError: complete but corrupt.
    """
    start = buf.find(b"\xff\xff")
    if start < 0:
        return None, max(0, len(buf) - 1)
    if start > 0:
        return None, start
    if len(buf) >= 3 and buf[2] == 0xFF:
        return None, 1  # FF FF FF: the header starts one byte later
    if len(buf) < 4:
        return None, 0
    length = buf[3]
    if length < 2:
        return None, 2
    total = 4 + length
    if len(buf) < total:
        return None, 0
    if checksum(buf[2:total - 1]) != buf[total - 1]:
        raise ChecksumError(f"Feetech checksum mismatch (got {buf[total - 1]:#04x})", total)
    return (buf[2], buf[4], buf[5:total - 1]), total


class FeetechSTS(Codec):
    """SCS/STS codec."""

    name = "feetech_sts"
    broadcast_id = BROADCAST_ID
    id_range = range(0, 253)                    # 0..252 (the SDK's MAX_ID 0xFC); 254 broadcasts
    default_baud = 1_000_000                    # STS factory rate (SMS RS-485 models ship at 115 200)
    default_model = "STS3215"

    def encode(self, inst: Instruction) -> bytes:
        """Instruction -> packet bytes."""
        if inst.kind is InstructionKind.PING:
            return packet(inst.servo_id, INST_PING)
        if inst.kind is InstructionKind.READ:
            return packet(inst.servo_id, INST_READ, bytes([inst.address, inst.length]))
        if inst.kind is InstructionKind.WRITE:
            return packet(inst.servo_id, INST_WRITE, bytes([inst.address]) + inst.data)
        if inst.kind is InstructionKind.SYNC_WRITE:
            params = bytearray([inst.address, inst.length])
            for sid, data in inst.items:
                params += bytes([sid]) + data
            return packet(BROADCAST_ID, INST_SYNC_WRITE, bytes(params))
        raise ValueError(f"Feetech has no instruction {inst.kind!r}")

    def decode(self, buf: bytes) -> tuple[Instruction | None, int]:
        """Packet bytes -> instruction (servo side)."""
        frame, used = split_packet(buf)
        if frame is None:
            return None, used
        sid, code, params = frame
        kind = _KINDS.get(code, InstructionKind.OTHER)
        if code == INST_READ and len(params) == 2:
            return Instruction(kind, sid, params[0], params[1]), used
        if code == INST_WRITE and len(params) >= 1:
            return Instruction(kind, sid, params[0], len(params) - 1, params[1:]), used
        if code == INST_SYNC_WRITE and len(params) >= 2:
            address, size, chunk = params[0], params[1], params[2:]
            items = tuple((chunk[i], chunk[i + 1:i + 1 + size]) for i in range(0, len(chunk), 1 + size))
            return Instruction(kind, sid, address, size, items=items), used
        return Instruction(kind, sid, data=params), used

    def encode_reply(self, inst: Instruction, reply: Reply) -> bytes:
        """Status packet: error byte in the instruction's place, then the data."""
        return packet(reply.servo_id, reply.error, reply.data)

    def decode_reply(self, buf: bytes, inst: Instruction) -> tuple[Reply | None, int]:
        """Status packet bytes -> reply (host side)."""
        frame, used = split_packet(buf)
        if frame is None:
            return None, used
        sid, error, params = frame
        return fitting(Reply(sid, error, params), inst), used

    def expects_reply(self, inst: Instruction) -> bool:
        """Unicast instructions are answered (response level 1); broadcasts and sync writes are not."""
        return inst.kind is not InstructionKind.SYNC_WRITE and inst.servo_id != BROADCAST_ID
