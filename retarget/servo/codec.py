"""The codec interface shared by the three protocols: instructions and replies <-> bytes, both directions.

A codec is pure (no I/O). The host side encodes an `Instruction` and decodes the `Reply`; the servo side
(the emulator) decodes the instruction and encodes the reply, so every packet type round-trips.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass


class ChecksumError(ValueError):
    """A complete frame whose checksum does not match; `consumed` bytes should be dropped."""

    def __init__(self, message: str, consumed: int) -> None:
        super().__init__(message)
        self.consumed = consumed


@dataclass(frozen=True)
class Instruction:
    """A host -> servo command, protocol-neutral."""

    kind: str                                   # "ping" | "read" | "write" | "sync_write"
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
    return Instruction("ping", servo_id)


def read(servo_id: int, address: int, length: int) -> Instruction:
    """Read `length` bytes of the control table from `address`."""
    return Instruction("read", servo_id, address, length)


def write(servo_id: int, address: int, data: bytes) -> Instruction:
    """Write `data` into the control table at `address`."""
    return Instruction("write", servo_id, address, len(data), bytes(data))


def sync_write(broadcast_id: int, address: int, values: dict[int, bytes]) -> Instruction:
    """Write the same register of many servos in one packet; every value has the same length."""
    lengths = {len(v) for v in values.values()}
    if len(lengths) != 1:
        raise ValueError("sync write needs one data length for every servo")
    return Instruction("sync_write", broadcast_id, address, lengths.pop(),
                       items=tuple((int(k), bytes(v)) for k, v in values.items()))


class Codec(ABC):
    """Bytes <-> instructions and replies for one protocol."""

    name: str
    broadcast_id: int
    ping_data_length: int = 0                   # bytes a ping reply carries (Dynamixel: model + firmware)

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
        """(reply, bytes consumed) from the front of `buf`; (None, junk skipped) while incomplete."""

    @abstractmethod
    def expects_reply(self, inst: Instruction) -> bool:
        """Whether a servo answers this instruction (broadcasts and sync writes get no answer)."""

    def reply_size(self, inst: Instruction) -> int:
        """Bytes of the reply to `inst` (0 when none), for bus timing."""
        if not self.expects_reply(inst):
            return 0
        sizes = {"read": inst.length, "ping": self.ping_data_length}
        data = bytes(sizes.get(inst.kind, 0))
        return len(self.encode_reply(inst, Reply(inst.servo_id, 0, data)))
