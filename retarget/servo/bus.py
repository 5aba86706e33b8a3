"""The host side of a servo bus: a codec over a transport, in the servo map's units (ticks)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

from . import codec_for
from .codec import ChecksumError, Codec, Instruction, Reply, ping, read, sync_write
from .config import ServoMap, ServoSpec
from .transport import BusError, SerialTransport

log = logging.getLogger(__name__)

FUTABA_GOAL_TIME_UNIT = 0.01   # s per unit of the RS30x goal time register (right after goal position)


@dataclass(frozen=True)
class PingResult:
    """A servo that answered a ping."""

    id: int
    model_number: int | None
    position: int | None


class ServoBus:
    """Send instructions and wait for replies with deadlines; every failure is a BusError naming the servo.

    Without a transport it only builds instructions (dry runs, bus timing).
    """

    def __init__(self, transport: SerialTransport | None, servo_map: ServoMap, codec: Codec | None = None,
                 timeout: float = 0.05) -> None:
        self.transport = transport
        self.map = servo_map
        self.codec = codec or codec_for(servo_map.protocol)
        self.timeout = timeout

    def send(self, inst: Instruction) -> int:
        """Send an instruction that gets no reply; returns the bytes sent."""
        raw = self.codec.encode(inst)
        self.transport.write(raw)
        return len(raw)

    def request(self, inst: Instruction, timeout: float | None = None) -> Reply:
        """Send an instruction and return the servo's reply, or raise BusError."""
        timeout = self.timeout if timeout is None else timeout
        self.transport.reset_input()
        self.transport.write(self.codec.encode(inst))
        want = self.codec.reply_size(inst)
        buf = b""
        deadline = time.perf_counter() + timeout
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                raise BusError(f"servo {inst.servo_id}: no reply to {inst.kind} within {timeout * 1e3:.0f} ms")
            buf += self.transport.read(max(1, want - len(buf)), remaining)
            while buf:
                try:
                    reply, used = self.codec.decode_reply(buf, inst)
                except ChecksumError as exc:
                    raise BusError(f"servo {inst.servo_id}: corrupt reply to {inst.kind} ({exc})") from None
                if used == 0:
                    break
                buf = buf[used:]
                if reply is not None and reply.servo_id == inst.servo_id:
                    return reply

    def ping(self, servo_id: int, timeout: float | None = None) -> PingResult | None:
        """Who is at `servo_id`: model number (where the protocol tells) and position, or None."""
        try:
            reply = self.request(ping(servo_id), timeout)
        except BusError as exc:
            if "corrupt" in str(exc):
                raise
            return None
        spec = self._spec_or_none(servo_id)
        model = spec.model if spec is not None else self.map.servos[0].model
        if len(reply.data) >= 2:
            number = int.from_bytes(reply.data[:2], "little")
        else:  # Futaba and Feetech pings carry no model number: read it
            reg = model.model_register
            number = int.from_bytes(self.request(read(servo_id, reg.address, reg.size), timeout).data,
                                    "big" if model.big_endian else "little")
        position = self.read_position(spec, timeout) if spec is not None else None
        return PingResult(servo_id, number, position)

    def _spec_or_none(self, servo_id: int) -> ServoSpec | None:
        """The map's entry for an id, if any."""
        try:
            return self.map.by_id(servo_id)
        except KeyError:
            return None

    def read_position(self, spec: ServoSpec, timeout: float | None = None) -> int:
        """Present position of one servo (ticks)."""
        reg = spec.model.present_position
        reply = self.request(read(spec.id, reg.address, reg.size), timeout)
        if len(reply.data) != reg.size:
            raise BusError(f"servo {spec.id}: read returned {len(reply.data)} bytes, expected {reg.size}")
        return spec.model.unpack(reply.data)

    def goal_instruction(self, ticks: list[int], period: float) -> Instruction:
        """One sync write of every servo's goal (Futaba: with the goal time of one period)."""
        model = self.map.servos[0].model
        reg = model.goal_position
        values = {}
        for spec, tick in zip(self.map.servos, ticks):
            data = spec.model.pack(tick, reg.size)
            if self.map.protocol == "futaba_rs30x":
                data += int(round(period / FUTABA_GOAL_TIME_UNIT)).to_bytes(2, "little")
            values[spec.id] = data
        return sync_write(self.codec.broadcast_id, reg.address, values)

    def write_goals(self, ticks: list[int], period: float) -> int:
        """Send every servo's goal; returns bytes sent."""
        return self.send(self.goal_instruction(ticks, period))

    def torque_instruction(self, on: bool) -> Instruction:
        """One sync write of every servo's torque enable."""
        reg = self.map.servos[0].model.torque_enable
        return sync_write(self.codec.broadcast_id, reg.address, {s.id: bytes([int(on)]) for s in self.map.servos})

    def set_torque(self, on: bool) -> int:
        """Torque on or off for every servo; returns bytes sent."""
        return self.send(self.torque_instruction(on))
