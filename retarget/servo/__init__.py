"""Streaming to servos: protocol codecs (pure), transports (pyserial, virtual bus), the streamer.

servo/ knows no Labanotation: it plays a Trajectory through a ServoMap within JointLimits.
"""

from __future__ import annotations

from .codec import Codec
from .dynamixel import Dynamixel2
from .feetech import FeetechSTS
from .futaba import FutabaRS30x

CODECS: dict[str, type[Codec]] = {c.name: c for c in (Dynamixel2, FutabaRS30x, FeetechSTS)}


def codec_for(protocol: str) -> Codec:
    """The codec of a protocol name."""
    return CODECS[protocol]()
