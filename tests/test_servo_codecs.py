"""Codec round trips, checksums both ways, and byte equality with the vendors' own SDKs."""

from __future__ import annotations

import dynamixel_sdk as dxl  # ROBOTIS's SDK, in the [test] extra: the byte-level reference
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from retarget.servo import CODECS, codec_for
from retarget.servo.bus import ServoBus
from retarget.servo.codec import (
    ChecksumError,
    CorruptReply,
    Instruction,
    InstructionKind,
    Reply,
    ping,
    read,
    sync_write,
    write,
)
from retarget.servo.config import MODELS, parse_servo_map
from retarget.servo.dynamixel import INST_STATUS, crc16, stuff, unstuff
from retarget.servo.dynamixel import packet as dynamixel_packet
from retarget.servo.emulator import EmulatedServo
from retarget.servo.futaba import checksum as futaba_checksum

PROTOCOLS = ["dynamixel2", "futaba_rs30x", "feetech_sts"]


class RecordingPort:
    """A stand-in for the SDKs' PortHandler: records what is written, answers with canned bytes."""

    def __init__(self, answer: bytes = b"") -> None:
        self.written = bytearray()
        self.answer = bytearray(answer)
        self.is_using = False

    def clearPort(self) -> None:
        pass

    def writePort(self, packet) -> int:
        self.written += bytes(packet)
        return len(packet)

    def readPort(self, length: int) -> bytes:
        out, self.answer = bytes(self.answer[:length]), self.answer[length:]
        return out

    def setPacketTimeout(self, _length) -> None:
        pass

    def setPacketTimeoutMillis(self, _ms) -> None:
        pass

    def isPacketTimeout(self) -> bool:
        return True

    def getBaudRate(self) -> int:
        return 1_000_000


ids = st.integers(0, 252)
payload = st.binary(min_size=1, max_size=8)


def instructions(protocol: str):
    """Instructions a host sends, within each protocol's field widths."""
    addr = st.integers(0, 255) if protocol != "dynamixel2" else st.integers(0, 700)
    sid = st.integers(1, 127) if protocol == "futaba_rs30x" else ids
    width = st.integers(1, 4)
    syncs = width.flatmap(lambda w: st.dictionaries(sid, st.binary(min_size=w, max_size=w), min_size=1,
                                                    max_size=12))
    return st.one_of(
        sid.map(ping),
        st.builds(read, sid, addr, st.integers(1, 60)),
        st.builds(write, sid, addr, payload),
        st.builds(lambda a, v: sync_write(codec_for(protocol).broadcast_id, a, v), addr, syncs),
    )


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_instruction_round_trip(protocol):
    codec = codec_for(protocol)

    @settings(max_examples=150, deadline=None)
    @given(instructions(protocol), st.binary(max_size=5))
    def check(inst: Instruction, junk: bytes):
        raw = codec.encode(inst)
        back, used = codec.decode(raw)
        assert used == len(raw)
        assert back == inst
        # leading junk is skipped, never mistaken for a packet
        stream = junk.replace(raw[:2], b"") + raw
        while True:
            got, n = codec.decode(stream)
            assert n > 0
            stream = stream[n:]
            if got is not None:
                break
        assert got == inst and stream == b""

    check()


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_reply_round_trip_and_corruption(protocol):
    codec = codec_for(protocol)

    @settings(max_examples=150, deadline=None)
    @given(instructions(protocol), st.binary(max_size=8), st.integers(0, 127))
    def check(inst: Instruction, data: bytes, error: int):
        if not codec.expects_reply(inst):
            return
        if inst.kind is InstructionKind.PING:
            data = data[:codec.ping_data_length].ljust(codec.ping_data_length, b"\0")
            error = min(error, 1) if protocol == "futaba_rs30x" else error
        elif inst.kind is InstructionKind.READ:
            data = (data * inst.length)[:inst.length].ljust(inst.length, b"\0")
        else:
            data = b""
        reply = Reply(inst.servo_id, error, data)
        raw = codec.encode_reply(inst, reply)
        if b"\xff\xff\xfd" not in raw[4:]:  # byte stuffing aside, the size is known in advance
            assert len(raw) == codec.reply_size(inst)
        back, used = codec.decode_reply(raw, inst)
        assert (back, used) == (reply, len(raw))
        if len(raw) > 1:  # every multi-byte frame carries a checksum: one flipped bit is caught
            bad = bytearray(raw)
            bad[-1] ^= 0x01
            with pytest.raises(ChecksumError):
                codec.decode_reply(bytes(bad), inst)
        # half a frame is incomplete, not an error
        assert codec.decode_reply(raw[: max(1, len(raw) // 2)], inst)[0] is None or len(raw) == 1

    check()


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_corrupt_instruction_is_refused(protocol):
    codec = codec_for(protocol)
    raw = bytearray(codec.encode(sync_write(codec.broadcast_id, 30, {1: b"\x00\x02", 2: b"\xff\x01"})))
    raw[-2] ^= 0x40
    with pytest.raises(ChecksumError) as info:
        codec.decode(bytes(raw))
    assert info.value.consumed == len(raw)


# --- Dynamixel 2.0 against ROBOTIS's dynamixel-sdk -------------------------------------------------

def test_dynamixel_crc_matches_sdk_and_reference_packet():
    ph = dxl.PacketHandler(2.0)
    for data in (b"", b"\xff\xff\xfd\x00\x01\x03\x00\x01", bytes(range(256))):
        assert crc16(data) == ph.updateCRC(0, list(data), len(data))
    # the e-manual's ping example: FF FF FD 00 01 03 00 01 19 4E
    assert codec_for("dynamixel2").encode(ping(1)) == bytes.fromhex("fffffd0001030001194e")


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.integers(0, 252), st.integers(0, 4095), min_size=1, max_size=12),
       st.sampled_from(["XL-320", "XM430-W350"]))
def test_dynamixel_sync_write_goal_matches_sdk(goals, model_name):
    model = MODELS[model_name]
    reg = model.goal_position
    port = RecordingPort()
    ph = dxl.PacketHandler(2.0)
    group = dxl.GroupSyncWrite(port, ph, reg.address, reg.size)
    for sid, tick in goals.items():
        group.addParam(sid, list(model.pack(tick, reg.size)))
    assert group.txPacket() == dxl.COMM_SUCCESS
    ours = codec_for("dynamixel2").encode(
        sync_write(0xFE, reg.address, {sid: model.pack(t, reg.size) for sid, t in goals.items()}))
    assert ours == bytes(port.written)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 252), st.integers(0, 700), st.binary(min_size=1, max_size=6))
def test_dynamixel_write_read_ping_match_sdk(sid, address, data):
    assume(b"\xff\xff\xfd" not in bytes([address & 0xFF, address >> 8]) + data)  # see the stuffing test
    codec = codec_for("dynamixel2")
    ph = dxl.PacketHandler(2.0)
    port = RecordingPort()
    ph.writeTxOnly(port, sid, address, len(data), list(data))
    assert codec.encode(write(sid, address, data)) == bytes(port.written)
    port = RecordingPort()
    ph.readTx(port, sid, address, len(data))
    assert codec.encode(read(sid, address, len(data))) == bytes(port.written)
    # the SDK parses the status packet we build for the emulator
    port = RecordingPort(codec.encode_reply(read(sid, address, len(data)), Reply(sid, 0, data)))
    got, result, error = ph.readRx(port, sid, len(data))
    assert (result, error, bytes(got)) == (dxl.COMM_SUCCESS, 0, data)
    port = RecordingPort(codec.encode_reply(ping(sid), Reply(sid, 0, MODELS["XL-320"].pack(350, 2) + b"\x1d")))
    model, result, _ = ph.ping(port, sid)
    assert (model, result) == (350, dxl.COMM_SUCCESS)
    assert bytes(port.written) == codec.encode(ping(sid))


def test_dynamixel_torque_sync_write_matches_sdk():
    port = RecordingPort()
    group = dxl.GroupSyncWrite(port, dxl.PacketHandler(2.0), MODELS["XM430-W350"].torque_enable.address, 1)
    for sid in (1, 2, 3):
        group.addParam(sid, [1])
    group.txPacket()
    assert codec_for("dynamixel2").encode(sync_write(0xFE, 64, {1: b"\x01", 2: b"\x01", 3: b"\x01"})) \
        == bytes(port.written)


def test_dynamixel_byte_stuffing_follows_the_spec():
    # Goal data containing FF FF FD gets an extra FD and LEN counts it. (dynamixel-sdk 4.1.0's Python
    # addStuffing rebinds a local list when the length grows, so the SDK sends such packets unstuffed;
    # the spec, not that bug, is what a servo parses.)
    values = {1: bytes([0xFF, 0xFF, 0xFD, 0x00]), 2: bytes([0x00, 0xFF, 0xFF, 0xFD])}
    ours = codec_for("dynamixel2").encode(sync_write(0xFE, 116, values))
    body = bytes([0x83, 116, 0, 4, 0, 1, 0xFF, 0xFF, 0xFD, 0xFD, 0x00, 2, 0x00, 0xFF, 0xFF, 0xFD, 0xFD])
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, 0xFE, len(body) + 2, 0])
    crc = crc16(head + body)
    assert ours == head + body + bytes([crc & 0xFF, crc >> 8])
    back, _ = codec_for("dynamixel2").decode(ours)
    assert dict(back.items) == values


@given(st.binary(max_size=40))
@settings(max_examples=200, deadline=None)
def test_stuffing_round_trip(body):
    assert unstuff(stuff(body)) == body
    assert b"\xff\xff\xfd" not in stuff(body).replace(b"\xff\xff\xfd\xfd", b"")


# --- Feetech against feetech-servo-sdk (scservo_sdk) -----------------------------------------------

def test_feetech_packets_match_scservo_sdk():
    import scservo_sdk as scs  # feetech-servo-sdk, in the [test] extra
    codec = codec_for("feetech_sts")
    ph = scs.PacketHandler(0)  # STS: little-endian
    model = MODELS["STS3215"]
    goals = {1: 2048, 2: 0, 3: 4095, 6: 1000}
    port = RecordingPort()
    group = scs.GroupSyncWrite(port, ph, model.goal_position.address, 2)
    for sid, tick in goals.items():
        group.addParam(sid, list(model.pack(tick)))
    group.txPacket()
    assert codec.encode(sync_write(0xFE, 42, {k: model.pack(v) for k, v in goals.items()})) == bytes(port.written)
    port = RecordingPort()
    ph.write1ByteTxOnly(port, 5, model.torque_enable.address, 1)
    assert codec.encode(write(5, 40, b"\x01")) == bytes(port.written)
    port = RecordingPort()
    ph.readTx(port, 5, 56, 2)
    assert codec.encode(read(5, 56, 2)) == bytes(port.written)
    port = RecordingPort(codec.encode_reply(read(5, 56, 2), Reply(5, 0, model.pack(3000))))
    data, result, error = ph.readRx(port, 5, 2)
    assert (bytes(data), result, error) == (model.pack(3000), scs.COMM_SUCCESS, 0)


# --- Futaba against the RS303MR manual's examples ---------------------------------------------------

def test_futaba_long_packet_matches_manual_example():
    # manual p.23: goal positions 10.0, 10.0 and 50.0 degrees to ids 1, 2, 5
    model = MODELS["RS303MR"]
    raw = codec_for("futaba_rs30x").encode(sync_write(0, 0x1E, {1: model.pack(100), 2: model.pack(100),
                                                                5: model.pack(500)}))
    assert raw == bytes.fromhex("faaf00001e0303016400026400" "05f401ed")


def test_futaba_return_packet_matches_manual_example():
    # manual p.39: memory 42..59 of servo 1, checksum 0x32
    raw = bytes.fromhex("fddf01002a1201" "4efb000000000600ba030000000000000000" "32")
    inst = read(1, 0x2A, 18)
    reply, used = codec_for("futaba_rs30x").decode_reply(raw, inst)
    assert used == len(raw) and reply.servo_id == 1 and reply.error == 0
    assert MODELS["RS303MR"].unpack(reply.data[:2]) == -1202  # -120.2 degrees
    assert futaba_checksum(raw[2:-1]) == 0x32


def test_signed_and_big_endian_packing():
    assert MODELS["RS303MR"].pack(-1500) == (-1500).to_bytes(2, "little", signed=True)
    assert MODELS["RS303MR"].unpack(MODELS["RS303MR"].pack(-1500)) == -1500
    assert MODELS["SCS0009"].pack(0x0102) == b"\x01\x02"
    assert MODELS["XL-320"].pack(0x0102) == b"\x02\x01"


def test_futaba_memory_map_flag_reads_a_fixed_block():
    from retarget.servo.futaba import HEADER, packet
    codec = codec_for("futaba_rs30x")
    inst, used = codec.decode(packet(HEADER, 1, 0x09, 0x00, 0x00, 0x00))   # "return No. 42-59"
    assert inst == read(1, 42, 18) and used == 8


# --- protocol facts on the codecs --------------------------------------------------------------------

# (first id, last id, factory baud) from the vendors: ROBOTIS e-Manual (XL-320: ID 0 ~ 252, 1 Mbps),
# the RS303MR manual (No.4 Servo ID 1 ~ 127, No.6 Baud Rate 07H = 115 200 bps), feetech-servo-sdk
# (MAX_ID 0xFC) and Feetech's STS memory table (1 Mbps).
VENDOR_FACTS = {"dynamixel2": (0, 252, 1_000_000), "futaba_rs30x": (1, 127, 115_200),
                "feetech_sts": (0, 252, 1_000_000)}


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_codecs_carry_their_protocol_facts(protocol):
    codec = CODECS[protocol]
    assert (codec.id_range[0], codec.id_range[-1], codec.default_baud) == VENDOR_FACTS[protocol]
    assert codec.broadcast_id not in codec.id_range
    assert MODELS[codec.default_model].protocol == protocol


def _bus(protocol: str, model: str) -> ServoBus:
    """A transport-less bus over a two-servo map (it only builds instructions)."""
    servo = {"protocol": protocol, "model": model, "map": [{"id": 1, "joint": "a"}, {"id": 2, "joint": "b"}]}
    return ServoBus(None, parse_servo_map({"servo": servo}))


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_goal_payload_is_the_codecs_layout(protocol):
    """Futaba's goal carries the goal time (10 ms units) after the position; the others the position alone."""
    model = MODELS[CODECS[protocol].default_model]
    inst = _bus(protocol, model.name).goal_instruction([100, 300], period=0.02)
    time = b"\x02\x00" if protocol == "futaba_rs30x" else b""
    assert inst.kind is InstructionKind.SYNC_WRITE and inst.address == model.goal_position.address
    assert dict(inst.items) == {1: model.pack(100) + time, 2: model.pack(300) + time}


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_read_answered_with_another_length_is_a_corrupt_reply(protocol):
    """A frame can pass its checksum and still not answer the read: a type says so, not a message."""
    codec = codec_for(protocol)
    inst = read(1, 56, 2)
    with pytest.raises(CorruptReply):
        codec.decode_reply(codec.encode_reply(inst, Reply(1, 0, b"\x01")), inst)
    other = Reply(2, 0, b"\x01")   # another servo's packet is not this answer: left for the bus to skip
    assert codec.decode_reply(codec.encode_reply(inst, other), inst)[0] == other
    assert issubclass(ChecksumError, CorruptReply)


def test_dynamixel_status_without_its_error_byte_is_a_corrupt_reply():
    with pytest.raises(CorruptReply):
        codec_for("dynamixel2").decode_reply(dynamixel_packet(1, INST_STATUS), ping(1))


# --- Feetech STS position encoding: sign-magnitude with bit 15, as feetech-servo-sdk and lerobot have it

def test_sts_positions_in_the_servo_range_decode_as_feetech_sdk_does():
    """sms_sts.ReadPos is SCS_TOHOST(raw, 15): for 0..4095 bit 15 is clear, so the value is the raw one."""
    import scservo_sdk as scs
    model = MODELS["STS3215"]
    for raw in range(model.tick_min, model.tick_max + 1):
        assert model.unpack(raw.to_bytes(2, "little")) == scs.SCS_TOHOST(raw, 15) == raw
        assert model.pack(raw) == scs.SCS_TOSCS(raw, 15).to_bytes(2, "little")


def test_sts_position_bit_15_is_a_sign_bit_as_in_feetech_sdk():
    """A homing offset (or Phase bit 4) makes Present_Position negative: the servo sends 0x8000 | magnitude
    (feetech-servo-sdk sms_sts.ReadPos / WritePosEx; lerobot's STS_SMS_SERIES_ENCODINGS_TABLE)."""
    import scservo_sdk as scs
    model, codec = MODELS["STS3215"], codec_for("feetech_sts")
    for value in (-1, -300, -2047, -4095):
        raw = scs.SCS_TOSCS(value, 15)
        assert model.pack(value) == raw.to_bytes(2, "little")
        assert model.unpack(raw.to_bytes(2, "little")) == scs.SCS_TOHOST(raw, 15) == value
    inst = read(1, model.present_position.address, model.present_position.size)
    reply, _ = codec.decode_reply(codec.encode_reply(inst, Reply(1, 0, b"\x2c\x81")), inst)  # 0x812C
    assert model.unpack(reply.data) == -300
    servo = EmulatedServo(1, model, -300.0)        # the emulator stores and serves it the same way
    assert model.unpack(servo.read(inst.address, inst.length, servo.updated)) == -300
