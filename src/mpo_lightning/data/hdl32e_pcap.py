"""HDL-32E rotations from a classic pcap, decoded with NumPy a turn at a time.

``velodyne-decoder`` decodes every Velodyne model, but from Python it takes one packet per
call (a packet's 1,206 bytes converted to a C++ vector each time): ~5 ms a rotation here, half
of the stream's budget. This reader walks the pcap's record headers, keeps the UDP payloads of
HDL-32E single-return data packets and decodes a whole turn's packets at once. Its geometry is
velodyne-decoder's own, read off one crafted packet decoded by it (elevations, vertical offsets,
the in-block azimuth interpolation), and its turns are cut as velodyne-decoder cuts them, so
both give the same points (held by the tests on the real pcap).
Everything else, other models, dual returns, pcapng or other link layers, goes to
velodyne-decoder: :func:`probe` says which.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

PAYLOAD = 1206             # a Velodyne data packet's UDP payload
BLOCKS, LASERS = 12, 32    # an HDL-32E packet: 12 firings of 32 lasers
HDL32E = 0x21              # the factory byte's product id
SINGLE_RETURNS = (0x37, 0x38)  # strongest, last (0x39, dual, goes to velodyne-decoder)
FIRING_S, LASER_S = 46.08e-6, 1.152e-6
MIN_RANGE, MAX_RANGE = 0.1, 200.0  # velodyne-decoder's defaults (vd.Config)
MAX_TURN_S = 0.3           # velodyne-decoder's longest turn (~4 Hz)
_MAGIC = {b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
          b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9)}
_ETHERNET = 1
_YAW = np.radians(np.arange(36000) * 0.01)  # velodyne-decoder's 0.01 deg sin / cos tables
_COS, _SIN = np.cos(_YAW), np.sin(_YAW)


class Stamp(NamedTuple):
    host: float  # the capture time of the turn's last packet, as velodyne-decoder's TimePair.host


def probe(path: str | Path) -> str | None:
    """Why this file is not for the NumPy reader (velodyne-decoder then reads it), or None."""
    with open(path, "rb") as f:
        head = f.read(24)
        if len(head) < 24 or head[:4] not in _MAGIC:
            return "not a classic pcap (pcapng?)"
        order, _ = _MAGIC[head[:4]]
        if struct.unpack(order + "I", head[20:24])[0] != _ETHERNET:
            return "link layer is not Ethernet"
        for _, payload in _records(f, order, 1e-6, limit=200):
            if payload is not None:
                mode, product = payload[1204], payload[1205]
                if product != HDL32E:
                    return f"product id 0x{product:02x} is not an HDL-32E"
                if mode not in SINGLE_RETURNS:
                    return f"return mode 0x{mode:02x} (dual returns)"
                return None
    return "no Velodyne data packet in its first 200 records"


def _records(f, order: str, tick: float, limit: int | None = None):
    """(capture time, UDP payload or None) of each record: payloads of 1,206 bytes in IPv4 UDP
    over Ethernet (an 802.1Q tag allowed), None for any other frame."""
    header = struct.Struct(order + "IIII")
    n = 0
    while limit is None or n < limit:
        rec = f.read(16)
        if len(rec) < 16:
            return
        sec, frac, incl, _ = header.unpack(rec)
        frame = f.read(incl)
        if len(frame) < incl:
            return  # a capture cut short inside its last record
        n += 1
        yield sec + frac * tick, _udp_payload(frame)


def _udp_payload(frame: bytes) -> bytes | None:
    eth = 14
    if frame[12:14] == b"\x81\x00":  # 802.1Q VLAN tag
        eth = 18
    if len(frame) < eth + 28 or frame[eth - 2:eth] != b"\x08\x00" or frame[eth + 9] != 17:
        return None
    udp = eth + (frame[eth] & 0x0F) * 4
    payload = frame[udp + 8:]
    return payload if len(payload) == PAYLOAD else None


@lru_cache(maxsize=1)
def geometry() -> dict[str, np.ndarray]:
    """velodyne-decoder's HDL-32E lasers (firing order): sin / cos of the elevation, the
    vertical and horizontal offsets [m] and the ring, measured on a crafted packet whose
    firings alternate between 10 and 20 m at one azimuth."""
    import velodyne_decoder as vd

    pkt = np.zeros(PAYLOAD, np.uint8)
    blocks = pkt[:1200].reshape(BLOCKS, 100)
    blocks[:, 0], blocks[:, 1] = 0xFF, 0xEE
    units = np.where(np.arange(BLOCKS) % 2 == 0, 5000, 10000).astype("<u2")  # 2 mm units
    lasers = blocks[:, 4:].reshape(BLOCKS, LASERS, 3)
    lasers[..., :2] = units.view(np.uint8).reshape(BLOCKS, 1, 2)
    lasers[..., 2] = 100
    pkt[1204], pkt[1205] = SINGLE_RETURNS[0], HDL32E
    _, pts = vd.ScanDecoder(vd.Config()).decode(vd.PacketVector([vd.VelodynePacket(0.0, bytes(pkt))]))
    if pts.shape != (BLOCKS * LASERS, 8):
        raise RuntimeError(f"velodyne-decoder decoded the HDL-32E test packet as {pts.shape} points")
    p = pts.reshape(BLOCKS, LASERS, 8).astype(np.float64)
    rxy, z = np.hypot(p[..., 0], p[..., 1]), p[..., 2]
    sin, cos = (z[1] - z[0]) / 10.0, (rxy[1] - rxy[0]) / 10.0
    return {"sin": sin, "cos": cos, "dz": z[0] - 10.0 * sin, "dxy": rxy[0] - 10.0 * cos,
            "ring": p[0, :, 6].astype(np.int64)}


def decode_turn(payloads: np.ndarray) -> np.ndarray:
    """One turn's packets (n, 1206) uint8 -> points in velodyne-decoder's columns (x y z
    intensity time column ring return_type), as it decodes them: each laser's azimuth moved on
    from its firing's by the packet's mean rotation rate over its 1.152 us slots, rounded to
    0.01 deg; zero and out-of-range returns dropped, and a packet's firings from the first one
    that is not flagged as such (a mangled packet)."""
    g = geometry()
    n = len(payloads)
    blocks = payloads[:, :1200].reshape(n, BLOCKS, 100)
    lasers = blocks[..., 4:].reshape(n, BLOCKS, LASERS, 3)
    raw = lasers[..., 0].astype(np.int32) | lasers[..., 1].astype(np.int32) << 8  # 2 mm units
    intact = np.cumprod((blocks[..., 0] == 0xFF) & (blocks[..., 1] == 0xEE), axis=1, dtype=bool)
    keep = (raw >= int(np.ceil(MIN_RANGE / 0.002))) & (raw <= int(MAX_RANGE / 0.002)) & intact[..., None]
    idx = np.flatnonzero(keep)  # the kept returns, in packet, firing, laser order
    firing, laser = idx // LASERS, idx % LASERS
    packet = firing // BLOCKS
    azimuth = (blocks[..., 2].astype(np.int32) | blocks[..., 3].astype(np.int32) << 8).ravel()
    per_packet = azimuth.reshape(n, BLOCKS)
    rate = ((per_packet[:, -1] - per_packet[:, 0]) % 36000).astype(np.float32) \
        / np.float32((BLOCKS - 1) * FIRING_S)
    slot = np.float32(LASER_S) * laser.astype(np.float32)
    yaw = np.floor(azimuth[firing].astype(np.float32) + rate[packet] * slot + np.float32(0.5))
    yaw = yaw.astype(np.int64) % 36000
    distance = raw.ravel()[idx] * 0.002
    rxy = distance * g["cos"][laser] + g["dxy"][laser]
    device = payloads[:, 1200:1204].copy().view("<u4")[:, 0].astype(np.float64) * 1e-6
    out = np.empty((len(idx), 8), np.float32)
    out[:, 0] = rxy * _COS[yaw]
    out[:, 1] = -rxy * _SIN[yaw]
    out[:, 2] = distance * g["sin"][laser] + g["dz"][laser]
    out[:, 3] = lasers.reshape(-1, 3)[idx, 2]
    out[:, 4] = (device - device[-1])[packet] + (firing % BLOCKS) * FIRING_S + slot
    out[:, 5] = (np.cumsum(intact.ravel()) - 1)[firing]  # counts the firings decoded
    out[:, 6] = g["ring"][laser]
    out[:, 7] = 1.0
    return out


def read_turns(path: str | Path) -> Iterator[tuple[Stamp, np.ndarray]]:
    """(stamp, points) per turn, batched as velodyne-decoder batches packets (call
    :func:`probe` first): by each packet's last azimuth, a turn ends with the packet at which
    its coverage from the previous turn's last azimuth wraps past 180 deg, so it spans a
    little more than 360 deg; a turn that would last over 0.3 s ends before the late packet,
    which starts the next turn, its coverage counted from the closed turn's last azimuth."""
    with open(path, "rb") as f:
        order, tick = _MAGIC[f.read(24)[:4]]
        turn: list[bytes] = []
        start = None
        first_time = last_time = 0.0
        last_azimuth = 0
        coverage = 0
        for stamp, payload in _records(f, order, tick):
            if payload is None:
                continue
            azimuth = payload[1102] + 256 * payload[1103]  # the last block's, 0.01 deg
            if turn and stamp - first_time > MAX_TURN_S:  # the late packet starts the next
                yield Stamp(last_time), _decoded(turn)
                turn, start, coverage = [], last_azimuth, 0
            if start is None:
                start = azimuth
            if not turn:
                first_time = stamp
            turn.append(payload)
            last_time, last_azimuth = stamp, azimuth
            now = (azimuth - start) % 36000
            done, coverage = coverage > 18000 and coverage > now, now
            if done:
                yield Stamp(stamp), _decoded(turn)
                turn, start, coverage = [], azimuth, 0
        if turn:
            yield Stamp(last_time), _decoded(turn)


def _decoded(payloads: list[bytes]) -> np.ndarray:
    return decode_turn(np.frombuffer(b"".join(payloads), np.uint8).reshape(-1, PAYLOAD))
