"""Dynamixel Protocol 2.0: packets with CRC-16 and byte stuffing (XL-320 and X series).

Packet: FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS... | CRC_L CRC_H, where LEN counts INST, the
(stuffed) parameters and the CRC, and the CRC-16 (polynomial 0x8005) covers everything before it.
Wherever FF FF FD appears after the header an extra FD is inserted (byte stuffing).
"""

from __future__ import annotations

from .codec import ChecksumError, Codec, CorruptReply, Instruction, InstructionKind, Reply, fitting

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
INST_PING, INST_READ, INST_WRITE, INST_SYNC_WRITE, INST_STATUS = 0x01, 0x02, 0x03, 0x83, 0x55
_KINDS = {INST_PING: InstructionKind.PING, INST_READ: InstructionKind.READ, INST_WRITE: InstructionKind.WRITE,
          INST_SYNC_WRITE: InstructionKind.SYNC_WRITE}


def _crc_table() -> list[int]:
    """The CRC-16/BUYPASS table (polynomial 0x8005, no reflection) that Protocol 2.0 uses."""
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """Protocol 2.0 CRC of `data`."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert an FD after every FF FF FD in the instruction and parameters."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if byte == 0xFD and out[-3:-1] == b"\xff\xff":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Drop the FD inserted after every FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and out[-3:-1] == b"\xff\xff" and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def packet(servo_id: int, inst: int, params: bytes = b"") -> bytes:
    """A complete packet: header, id, length, stuffed instruction + parameters, CRC."""
    body = stuff(bytes([inst]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([servo_id, length & 0xFF, length >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def split_packet(buf: bytes) -> tuple[tuple[int, bytes] | None, int]:
    """((id, unstuffed instruction + parameters), consumed) from the front of `buf`.

    Returns (None, n) with n > 0 to drop junk before a header, (None, 0) while incomplete;
    raises ChecksumError for a complete packet with a wrong CRC.
    """
    start = buf.find(HEADER)
    if start < 0:
        return None, max(0, len(buf) - 3)
    if start > 0:
        return None, start
    if len(buf) < 7:
        return None, 0
    length = buf[5] | (buf[6] << 8)
    if length < 3:
        return None, 1
    total = 7 + length
    if len(buf) < total:
        return None, 0
    crc = buf[total - 2] | (buf[total - 1] << 8)
    if crc16(buf[:total - 2]) != crc:
        raise ChecksumError(f"Dynamixel CRC mismatch (got {crc:#06x})", total)
    return (buf[4], unstuff(buf[7:total - 2])), total


def _u16(value: int) -> bytes:
    """Little-endian 16-bit."""
    return bytes([value & 0xFF, (value >> 8) & 0xFF])


class Dynamixel2(Codec):
    """Protocol 2.0 codec."""

    name = "dynamixel2"
    broadcast_id = BROADCAST_ID
    id_range = range(0, 253)                    # 0..252 (e-Manual); 253 is reserved, 254 broadcasts
    default_baud = 1_000_000                    # the XL-320's factory rate (X series ship at 57 600)
    default_model = "XL-320"
    ping_data_length = 3

    def encode(self, inst: Instruction) -> bytes:
        """Instruction -> packet bytes."""
        if inst.kind is InstructionKind.PING:
            return packet(inst.servo_id, INST_PING)
        if inst.kind is InstructionKind.READ:
            return packet(inst.servo_id, INST_READ, _u16(inst.address) + _u16(inst.length))
        if inst.kind is InstructionKind.WRITE:
            return packet(inst.servo_id, INST_WRITE, _u16(inst.address) + inst.data)
        if inst.kind is InstructionKind.SYNC_WRITE:
            params = bytearray(_u16(inst.address) + _u16(inst.length))
            for sid, data in inst.items:
                params += bytes([sid]) + data
            return packet(BROADCAST_ID, INST_SYNC_WRITE, bytes(params))
        raise ValueError(f"Dynamixel 2.0 has no instruction {inst.kind!r}")

    def decode(self, buf: bytes) -> tuple[Instruction | None, int]:
        """Packet bytes -> instruction (servo side)."""
        frame, used = split_packet(buf)
        if frame is None:
            return None, used
        sid, body = frame
        code, params = body[0], body[1:]
        kind = _KINDS.get(code, InstructionKind.OTHER)
        if code == INST_READ and len(params) == 4:
            return Instruction(kind, sid, params[0] | params[1] << 8, params[2] | params[3] << 8), used
        if code == INST_WRITE and len(params) >= 2:
            data = params[2:]
            return Instruction(kind, sid, params[0] | params[1] << 8, len(data), data), used
        if code == INST_SYNC_WRITE and len(params) >= 4:
            address, size = params[0] | params[1] << 8, params[2] | params[3] << 8
            chunk = params[4:]
            items = tuple((chunk[i], chunk[i + 1:i + 1 + size]) for i in range(0, len(chunk), 1 + size))
            return Instruction(kind, sid, address, size, items=items), used
        return Instruction(kind, sid, data=params), used

    def encode_reply(self, inst: Instruction, reply: Reply) -> bytes:
        """Status packet: instruction 0x55, error byte, parameters."""
        return packet(reply.servo_id, INST_STATUS, bytes([reply.error]) + reply.data)

    def decode_reply(self, buf: bytes, inst: Instruction) -> tuple[Reply | None, int]:
        """Status packet bytes -> reply (host side)."""
        frame, used = split_packet(buf)
        if frame is None:
            return None, used
        sid, body = frame
        if body[0] != INST_STATUS:
            return None, used  # an echo of our own instruction or another packet: skip it
        if len(body) < 2:
            raise CorruptReply(f"Dynamixel status packet from servo {sid} without its error byte")
        return fitting(Reply(sid, body[1], body[2:]), inst), used

    def expects_reply(self, inst: Instruction) -> bool:
        """Every unicast instruction is answered (status return level 2)."""
        return inst.kind is not InstructionKind.SYNC_WRITE and inst.servo_id != BROADCAST_ID
