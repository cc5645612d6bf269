"""HDL-32E rotations from a classic pcap, decoded with NumPy a turn at a time.

``velodyne-decoder`` decodes every Velodyne model, but from Python it takes one packet per
call (a packet's 1,206 bytes converted to a C++ vector each time): ~5 ms a rotation here, half
of the stream's budget. This reader walks the pcap's record headers, keeps the UDP payloads of
HDL-32E single-return data packets and decodes a whole turn's packets at once. Its lasers are
velodyne-decoder's own, read off one crafted packet decoded by it (elevations and vertical
offsets); the azimuth of each laser, its rounding and the turns are computed as velodyne-decoder
computes them, so both give the same points (held by the tests on the real pcap).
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
STRONGEST, LAST_RETURN = 0x37, 0x38
SINGLE_RETURNS = (STRONGEST, LAST_RETURN)  # (0x39, dual returns, goes to velodyne-decoder)
FIRING_S, LASER_S = 46.08e-6, 1.152e-6
MIN_RANGE, MAX_RANGE = 0.1, 200.0  # velodyne-decoder's defaults (vd.Config)
MAX_TURN_S = 0.3           # velodyne-decoder's longest turn (~4 Hz)
_MAGIC = {b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
          b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9)}
_ETHERNET = 1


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
    mm = np.memmap(path, np.uint8, mode="r").view(np.ndarray)  # no memmap subclass per result
    for _, starts in _data_packets(mm, order, 1e-6, max_records=200):
        if len(starts):
            mode, product = int(mm[starts[0] + 1204]), int(mm[starts[0] + 1205])
            if product != HDL32E:
                return f"product id 0x{product:02x} is not an HDL-32E"
            if mode not in SINGLE_RETURNS:
                return f"return mode 0x{mode:02x} (dual returns)"
            return None
    return "no Velodyne data packet in its first 200 records"


def _data_packets(mm: np.ndarray, order: str, tick: float, chunk: int = 4096,
                  max_records: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(capture times, payload offsets) of the data packets in a memory-mapped pcap, a chunk of
    records at a time: UDP payloads of 1,206 bytes in IPv4 over Ethernet (an 802.1Q tag
    allowed), the frames checked with NumPy; a record cut short ends the capture."""
    header = struct.Struct(order + "IIII")
    off, size, seen = 24, len(mm), 0
    while off + 16 <= size and (max_records is None or seen < max_records):
        starts, lengths, times = [], [], []
        while off + 16 <= size and len(starts) < chunk and (max_records is None or seen < max_records):
            sec, frac, incl, _ = header.unpack_from(mm, off)
            if off + 16 + incl > size:
                off = size
                break
            seen += 1
            if incl >= 42 + PAYLOAD:
                starts.append(off + 16)
                lengths.append(incl)
                times.append(sec + frac * tick)
            off += 16 + incl
        s = np.asarray(starts, np.int64)
        vlan = (mm[s + 12] == 0x81) & (mm[s + 13] == 0x00)
        eth = s + np.where(vlan, 18, 14)
        udp = eth + (mm[eth] & 0x0F).astype(np.int64) * 4 + 8
        ok = (mm[eth - 2] == 0x08) & (mm[eth - 1] == 0x00) & (mm[eth + 9] == 17) \
            & (s + np.asarray(lengths, np.int64) - udp == PAYLOAD)
        yield np.asarray(times, np.float64)[ok], udp[ok]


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
    f32 = np.float32
    return {"sin": sin.astype(f32), "cos": cos.astype(f32), "dz": (z[0] - 10.0 * sin).astype(f32),
            "dxy": (rxy[0] - 10.0 * cos).astype(f32), "ring": p[0, :, 6].astype(np.int64)}


def decode_turn(payloads: np.ndarray) -> np.ndarray:
    """One turn's packets (n, 1206) uint8 -> points in velodyne-decoder's columns (x y z
    intensity time column ring return_type), as it decodes them: each laser's azimuth moved on
    from its firing's by the packet's mean rotation rate over its 1.152 us slots, rounded to
    0.01 deg; zero and out-of-range returns dropped, and a packet's firings from the first one
    that is not flagged as such (a mangled packet)."""
    g = geometry()
    n = len(payloads)
    f32 = np.float32
    blocks = payloads[:, :1200].reshape(n, BLOCKS, 100)
    lasers = blocks[..., 4:].reshape(n * BLOCKS, LASERS, 3)
    raw = lasers[..., 0] | lasers[..., 1].astype(np.uint16) << 8  # 2 mm units
    intact = np.cumprod((blocks[..., 0] == 0xFF) & (blocks[..., 1] == 0xEE), axis=1, dtype=bool).ravel()
    keep = (raw >= int(np.ceil(MIN_RANGE / 0.002))) & (raw <= int(MAX_RANGE / 0.002)) & intact[:, None]
    # every firing x laser at once (float32, as velodyne-decoder), then the kept returns
    azimuth = blocks[..., 2] | blocks[..., 3].astype(np.uint16) << 8  # (n, 12), 0.01 deg
    rate = ((azimuth[:, -1].astype(np.int32) - azimuth[:, 0]) % 36000).astype(f32) \
        * f32(LASER_S / ((BLOCKS - 1) * FIRING_S))  # per laser slot
    yaw = azimuth.astype(f32)[..., None] + rate[:, None, None] * np.arange(LASERS, dtype=f32)
    yaw = np.floor(yaw + f32(0.5)).reshape(n * BLOCKS, LASERS)
    yaw[yaw >= 36000] -= 36000
    yaw *= f32(np.pi / 18000)
    distance = raw.astype(f32) * f32(0.002)
    rxy = distance * g["cos"] + g["dxy"]
    device = payloads[:, 1200:1204].copy().view("<u4")[:, 0].astype(np.float64) * 1e-6
    firing_time = ((device - device[-1])[:, None] + np.arange(BLOCKS) * FIRING_S).astype(f32).ravel()
    idx = np.flatnonzero(keep)  # in firing, laser order
    firing, laser = idx >> 5, idx & 31
    out = np.empty((len(idx), 8), f32, order="F")  # columns written whole
    out[:, 0] = (rxy * np.cos(yaw)).ravel()[idx]
    out[:, 1] = (-rxy * np.sin(yaw)).ravel()[idx]
    out[:, 2] = (distance * g["sin"] + g["dz"]).ravel()[idx]
    out[:, 3] = lasers[..., 2].ravel()[idx]
    out[:, 4] = (firing_time[:, None] + np.arange(LASERS, dtype=f32) * f32(LASER_S)).ravel()[idx]
    out[:, 5] = (np.cumsum(intact) - 1)[firing]  # counts the firings decoded
    out[:, 6] = g["ring"][laser]
    out[:, 7] = np.where(payloads[:, 1204] == LAST_RETURN, 2.0, 1.0)[firing // BLOCKS]  # as vd's
    return out


def read_turns(path: str | Path) -> Iterator[tuple[Stamp, np.ndarray]]:
    """(stamp, points) per turn, batched as velodyne-decoder batches packets (call
    :func:`probe` first): by each packet's last azimuth, a turn ends with the packet at which
    its coverage from the previous turn's last azimuth wraps past 180 deg, so it spans a
    little more than 360 deg; a turn that would last over 0.3 s ends before the late packet,
    which starts the next turn, its coverage counted from the closed turn's last azimuth."""
    with open(path, "rb") as f:
        order, tick = _MAGIC[f.read(24)[:4]]
    mm = np.memmap(path, np.uint8, mode="r").view(np.ndarray)  # no memmap subclass per result
    turn: list[int] = []
    start = None
    first_time = last_time = 0.0
    last_azimuth = coverage = 0
    for times, starts in _data_packets(mm, order, tick):
        azimuths = (mm[starts + 1102].astype(np.int64) | mm[starts + 1103].astype(np.int64) << 8)
        for stamp, at, azimuth in zip(times.tolist(), starts.tolist(), azimuths.tolist()):
            if turn and stamp - first_time > MAX_TURN_S:  # the late packet starts the next
                yield Stamp(last_time), _decoded(mm, turn)
                turn, start, coverage = [], last_azimuth, 0
            if start is None:
                start = azimuth
            if not turn:
                first_time = stamp
            turn.append(at)
            last_time, last_azimuth = stamp, azimuth
            now = (azimuth - start) % 36000
            done, coverage = coverage > 18000 and coverage > now, now
            if done:
                yield Stamp(stamp), _decoded(mm, turn)
                turn, start, coverage = [], azimuth, 0
    if turn:
        yield Stamp(last_time), _decoded(mm, turn)


def _decoded(mm: np.ndarray, starts: list[int]) -> np.ndarray:
    payloads = mm[np.asarray(starts, np.int64)[:, None] + np.arange(PAYLOAD)]
    # probe() saw the first packet only: a capture of two sensors, or one that switches to dual
    # returns, would otherwise be decoded as HDL-32E single returns without a word
    odd = (payloads[:, 1205] != HDL32E) | ~np.isin(payloads[:, 1204], SINGLE_RETURNS)
    if odd.any():
        i = int(np.argmax(odd))
        raise ValueError(f"a data packet at byte {starts[i]} is not HDL-32E single-return (product "
                         f"0x{payloads[i, 1205]:02x}, mode 0x{payloads[i, 1204]:02x}) after ones that "
                         "are: one sensor and return mode per pcap")
    return decode_turn(payloads)
