"""The codec interface shared by the three protocols: instructions and replies <-> bytes, both directions.

A codec is pure (no I/O). The host side encodes an `Instruction` and decodes the `Reply`; the servo side
(the emulator) decodes the instruction and encodes the reply, so every packet type round-trips.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum


class CorruptReply(ValueError):
    """What came back cannot be trusted: a bad checksum, or a frame that does not fit the request.

    Callers tell it from "no reply yet" by type (decode_reply returns None while a frame is incomplete).
    """


class ChecksumError(CorruptReply):
    """A complete frame whose checksum does not match; `consumed` bytes should be dropped.

    Both directions raise it (the emulator drops corrupt instructions by `consumed`); on the host side it
    is one kind of CorruptReply, so the bus needs one except clause.
    """

    def __init__(self, message: str, consumed: int) -> None:
        super().__init__(message)
        self.consumed = consumed


class InstructionKind(StrEnum):
    """What an instruction asks; a StrEnum so logs and messages read "read", not "InstructionKind.READ"."""

    PING = "ping"
    READ = "read"
    WRITE = "write"
    SYNC_WRITE = "sync_write"
    OTHER = "other"                             # decoded on the servo side, never sent: the emulator ignores it


@dataclass(frozen=True)
class Instruction:
    """A host -> servo command, protocol-neutral."""

    kind: InstructionKind
    servo_id: int                               # the broadcast id for sync writes
    address: int = 0
    length: int = 0                             # bytes to read, or bytes per servo in a sync write
    data: bytes = b""                           # write payload
    items: tuple[tuple[int, bytes], ...] = ()   # sync write: (servo id, data) in send order


@dataclass(frozen=True)
class Reply:
    """A servo -> host status: who answered, its error bits, and the data it returned."""

    servo_id: int
    error: int = 0
    data: bytes = b""


def ping(servo_id: int) -> Instruction:
    """Is servo `servo_id` there (and what model is it)?"""
    return Instruction(InstructionKind.PING, servo_id)


def read(servo_id: int, address: int, length: int) -> Instruction:
    """Read `length` bytes of the control table from `address`."""
    return Instruction(InstructionKind.READ, servo_id, address, length)


def write(servo_id: int, address: int, data: bytes) -> Instruction:
    """Write `data` into the control table at `address`."""
    return Instruction(InstructionKind.WRITE, servo_id, address, len(data), bytes(data))


def sync_write(broadcast_id: int, address: int, values: dict[int, bytes]) -> Instruction:
    """Write the same register of many servos in one packet; every value has the same length."""
    lengths = {len(v) for v in values.values()}
    if len(lengths) != 1:
        raise ValueError("sync write needs one data length for every servo")
    return Instruction(InstructionKind.SYNC_WRITE, broadcast_id, address, lengths.pop(),
                       items=tuple((int(k), bytes(v)) for k, v in values.items()))


def fitting(reply: Reply, inst: Instruction) -> Reply:
    """`reply`, unless it answers a read of the addressed servo with another byte count than was asked.

    A frame can pass its checksum and still be no answer to this request; every codec's decode_reply
    checks it here, so callers get CorruptReply rather than short data to unpack.
    """
    if inst.kind is InstructionKind.READ and reply.servo_id == inst.servo_id and len(reply.data) != inst.length:
        raise CorruptReply(f"servo {reply.servo_id} returned {len(reply.data)} bytes, expected {inst.length}")
    return reply


class Codec(ABC):
    """Bytes <-> instructions and replies for one protocol."""

    name: str
    broadcast_id: int
    id_range: range                             # ids a servo map may give (the broadcast id is never one)
    default_baud: int                           # factory baud rate of `default_model`
    default_model: str                          # a servo/config.py MODELS name: what a scan assumes
    ping_data_length: int = 0                   # bytes a ping reply carries (Dynamixel: model + firmware)

    def goal_payload(self, position: bytes, period: float) -> bytes:
        """One servo's data in the goal sync write, from its packed goal position and the stream period.

        Most protocols write the position alone; a codec whose goal register is followed by a move time
        the servo needs (Futaba) overrides this, so the bus builds every protocol's goals the same way.
        """
        return position

    @abstractmethod
    def encode(self, inst: Instruction) -> bytes:
        """The instruction packet's bytes."""

    @abstractmethod
    def decode(self, buf: bytes) -> tuple[Instruction | None, int]:
        """(instruction, bytes consumed) from the front of `buf`; (None, junk skipped) while incomplete."""

    @abstractmethod
    def encode_reply(self, inst: Instruction, reply: Reply) -> bytes:
        """The status packet a servo sends back for `inst`."""

    @abstractmethod
    def decode_reply(self, buf: bytes, inst: Instruction) -> tuple[Reply | None, int]:
        """(reply, bytes consumed) from the front of `buf`; (None, junk skipped) while incomplete.

        Raises CorruptReply for a frame that cannot be trusted (see `fitting`; ChecksumError is one).
        """

    @abstractmethod
    def expects_reply(self, inst: Instruction) -> bool:
        """Whether a servo answers this instruction (broadcasts and sync writes get no answer)."""

    def reply_size(self, inst: Instruction) -> int:
        """Bytes of the reply to `inst` (0 when none), for bus timing."""
        if not self.expects_reply(inst):
            return 0
        sizes = {InstructionKind.READ: inst.length, InstructionKind.PING: self.ping_data_length}
        data = bytes(sizes.get(inst.kind, 0))
        return len(self.encode_reply(inst, Reply(inst.servo_id, 0, data)))
