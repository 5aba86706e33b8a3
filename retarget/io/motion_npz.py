"""The retarget motion file (.npz): a Motion saved as NumPy arrays, to be read back exactly.

One compressed NumPy archive (`np.savez_compressed`), no pickles, with these arrays:

    positions   [T, J, 3] float, metres in the source's coordinates
    times       [T] float, seconds
    confidence  [T, J] float in [0, 1]
    joints      [J] str, canonical joint names (retarget.motion.KINECT_JOINTS)
    up_axis     () str, 'x', 'y' or 'z'
    source      () str, where the motion was read from (informational; `read` sets it to the .npz's path)

`Motion.meta` is not stored. Motion itself knows no file format; this module is the only place that
knows this one, and `retarget.io.read_capture` uses it for '.npz'. Writing is atomic (a temporary file
beside the target, then a rename), so a failed write leaves no half-written file.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion import Motion, check_plausible
from ..files import atomic_open


def write(motion: Motion, path: str | Path) -> None:
    """Save a Motion as .npz (atomically)."""
    with atomic_open(path, "wb") as handle:
        np.savez_compressed(handle, positions=motion.positions, times=motion.times,
                            confidence=motion.confidence, joints=np.array(motion.joints),
                            up_axis=np.array(motion.up_axis), source=np.array(motion.source))


def read(path: str | Path) -> Motion:
    """Load a Motion saved with `write`; InputError naming the file (and array) where it is not one, or holds
    what no capture does (coordinates beyond a kilometre, NaN where the joint is tracked, times beyond a day)."""
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):  # a bare .npy array, not an archive of named arrays
            raise ValueError("a single array, not an archive of named arrays")
        with data:
            motion = Motion(positions=data["positions"], times=data["times"],
                            confidence=data["confidence"], joints=[str(j) for j in np.atleast_1d(data["joints"])],
                            up_axis=str(data["up_axis"]), source=str(path))
    except (OSError, KeyError, ValueError, TypeError, EOFError, NotImplementedError, zipfile.BadZipFile,
            zlib.error) as exc:
        raise InputError(f"not a retarget motion file ({type(exc).__name__}: {exc})", path=path) from None
    return check_plausible(motion, path)
