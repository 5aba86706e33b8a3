"""Futaba RS30x command type (RS303MR): short and long packets with an XOR checksum, 0.1-degree units.

Host packet: FA AF | ID | FLAG | ADR | LEN | CNT | DATA... | SUM, SUM = XOR of ID through DATA.
A short packet addresses one servo (CNT 1 writes LEN bytes, CNT 0 with a return flag asks for data);
a long packet (ID 0, FLAG 0) writes LEN-1 bytes at ADR into CNT servos, each block [ID DATA...].
Return packet: FD DF | ID | FLAGS | ADR | LEN | CNT | DATA | SUM. An ACK request is answered with the
single byte 07 (ACK) or 08 (NACK). Writes are never answered.
"""

from __future__ import annotations

from functools import reduce

from .codec import ChecksumError, Codec, Instruction, InstructionKind, Reply, fitting

HEADER, RETURN_HEADER = b"\xfa\xaf", b"\xfd\xdf"
LONG_ID = 0x00
FLAG_NONE, FLAG_ACK, FLAG_RETURN_SPECIFIED = 0x00, 0x01, 0x0F
ACK, NACK = 0x07, 0x08
GOAL_TIME_UNIT = 0.01      # s per unit of the goal time register (0x20, right after goal position 0x1E)
# return flags that ask for a fixed block of the memory map: flag -> (first address, length)
MAP_BLOCKS = {0x03: (0, 30), 0x05: (30, 30), 0x07: (20, 10), 0x09: (42, 18), 0x0B: (30, 12), 0x0D: (60, 68)}


def checksum(body: bytes) -> int:
    """XOR of the bytes from ID to the end of the data."""
    return reduce(lambda a, b: a ^ b, body, 0)


def packet(header: bytes, servo_id: int, flag: int, address: int, length: int, count: int,
           data: bytes = b"") -> bytes:
    """A complete packet (host or return) with its checksum."""
    body = bytes([servo_id, flag, address, length, count]) + bytes(data)
    return header + body + bytes([checksum(body)])


def split_packet(buf: bytes, header: bytes) -> tuple[tuple[int, int, int, int, int, bytes] | None, int]:
    """((id, flag, adr, len, cnt, data), consumed) from the front of `buf`.

    (None, n > 0): drop n junk bytes; (None, 0): incomplete; ChecksumError: complete but corrupt.
    """
    start = buf.find(header)
    if start < 0:
        return None, max(0, len(buf) - 1)
    if start > 0:
        return None, start
    if len(buf) < 7:
        return None, 0
    sid, flag, address, length, count = buf[2:7]
    total = 8 + length * count
    if len(buf) < total:
        return None, 0
    if checksum(buf[2:total - 1]) != buf[total - 1]:
        raise ChecksumError(f"Futaba checksum mismatch (got {buf[total - 1]:#04x})", total)
    return (sid, flag, address, length, count, buf[7:total - 1]), total


class FutabaRS30x(Codec):
    """RS30x command-type codec."""

    name = "futaba_rs30x"
    broadcast_id = LONG_ID
    id_range = range(1, 128)                    # 1..127 (manual, No.4 Servo ID); 0 marks a long packet
    default_baud = 115_200                      # factory Baud Rate register 07H (manual, No.6)
    default_model = "RS303MR"

    def encode(self, inst: Instruction) -> bytes:
        """Instruction -> short or long packet."""
        if inst.kind is InstructionKind.PING:
            return packet(HEADER, inst.servo_id, FLAG_ACK, 0xFF, 0, 0)
        if inst.kind is InstructionKind.READ:
            return packet(HEADER, inst.servo_id, FLAG_RETURN_SPECIFIED, inst.address, inst.length, 0)
        if inst.kind is InstructionKind.WRITE:
            return packet(HEADER, inst.servo_id, FLAG_NONE, inst.address, len(inst.data), 1, inst.data)
        if inst.kind is InstructionKind.SYNC_WRITE:
            data = b"".join(bytes([sid]) + d for sid, d in inst.items)
            return packet(HEADER, LONG_ID, FLAG_NONE, inst.address, inst.length + 1, len(inst.items), data)
        raise ValueError(f"Futaba RS30x has no instruction {inst.kind!r}")

    def decode(self, buf: bytes) -> tuple[Instruction | None, int]:
        """Packet bytes -> instruction (servo side)."""
        frame, used = split_packet(buf, HEADER)
        if frame is None:
            return None, used
        sid, flag, address, length, count, data = frame
        if sid == LONG_ID:
            size = length - 1
            items = tuple((data[i], data[i + 1:i + length]) for i in range(0, len(data), length))
            return Instruction(InstructionKind.SYNC_WRITE, LONG_ID, address, size, items=items), used
        if flag == FLAG_ACK and count == 0:
            return Instruction(InstructionKind.PING, sid), used
        if flag == FLAG_RETURN_SPECIFIED and count == 0:
            return Instruction(InstructionKind.READ, sid, address, length), used
        if flag in MAP_BLOCKS and count == 0:
            return Instruction(InstructionKind.READ, sid, *MAP_BLOCKS[flag]), used
        if count == 1:
            return Instruction(InstructionKind.WRITE, sid, address, length, data), used
        return Instruction(InstructionKind.OTHER, sid, address, length, data), used

    def encode_reply(self, inst: Instruction, reply: Reply) -> bytes:
        """ACK byte for a ping, a return packet for a read."""
        if inst.kind is InstructionKind.PING:
            return bytes([NACK if reply.error else ACK])
        return packet(RETURN_HEADER, reply.servo_id, reply.error, inst.address, len(reply.data), 1, reply.data)

    def decode_reply(self, buf: bytes, inst: Instruction) -> tuple[Reply | None, int]:
        """Return bytes -> reply (host side)."""
        if inst.kind is InstructionKind.PING:
            for i, byte in enumerate(buf):
                if byte in (ACK, NACK):
                    return Reply(inst.servo_id, int(byte == NACK)), i + 1
            return None, len(buf)
        frame, used = split_packet(buf, RETURN_HEADER)
        if frame is None:
            return None, used
        sid, flags, _, _, _, data = frame
        return fitting(Reply(sid, flags, data), inst), used

    def expects_reply(self, inst: Instruction) -> bool:
        """Only ACK requests and memory reads are answered."""
        return inst.kind in (InstructionKind.PING, InstructionKind.READ)

    def goal_payload(self, position: bytes, period: float) -> bytes:
        """The goal position and then the goal time register: an RS30x reaches its goal in that time, so
        one stream period makes it move smoothly from one sample to the next instead of at full speed."""
        return position + int(round(period / GOAL_TIME_UNIT)).to_bytes(2, "little")
