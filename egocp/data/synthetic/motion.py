"""Head motion of a person cooking: per-participant styles and trajectory simulation.

A recording alternates between *working* at a kitchen station (the head nearly still,
gaze hopping between nearby points, an occasional fast glance elsewhere) and *walking* to
the next station (turn towards the way, walk with head bob and sway, turn to the work
surface). On top come physiological tremor (band-limited, about 6-12 Hz) and per-frame
registration jitter, which is what a structure-from-motion reconstruction adds to a real
trajectory. Each participant has a :class:`MotionStyle`; "High" styles move faster,
glance more, pause less and carry more jitter than "Low" ones. A recording's second half
uses a shifted activity mix (``second_half``), so that the two halves can differ as real
recordings do.

Units: millimetres, radians, frames at ``fps`` (30). Angles follow the camera convention of
:func:`look_rotation` (OpenCV camera: x right, y down, z forward; world z up).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.signal import butter, sosfiltfilt

from ...geometry import rotation_angle
from .scene import Kitchen

__all__ = ["MotionStyle", "STYLES", "HIGH_GROUP", "simulate_video", "look_rotation", "FPS"]

FPS = 30.0

#: The paper's High-motion participants (the rest are Low).
HIGH_GROUP = ("P01", "P06", "P07", "P08", "P10", "P12")


@dataclass(frozen=True)
class MotionStyle:
    """How one participant moves (mm, seconds, degrees).

    Attributes
    ----------
    eye_height : head height above the floor (mm).
    walk_speed : peak walking speed (mm/s).
    bob : vertical head-bob amplitude while walking (mm).
    step_hz : step frequency (Hz).
    turn_speed : peak head-turn speed when setting off or arriving (deg/s).
    glance_rate : fast glances to another station per second of work.
    glance_speed : peak speed of those glances (deg/s; up to about 300).
    fixation_s : mean time between gaze shifts while working (s).
    pause_s : mean time spent working at a station (s).
    drift : slow head drift while working, standard deviation (mm).
    tremor_mm, tremor_deg : physiological tremor, standard deviation.
    jitter_mm, jitter_deg : per-frame registration jitter, standard deviation.
    second_half : factors applied to ``pause_s``, ``glance_rate``, ``walk_speed`` and to
        the tremor and jitter in the recording's second half (a change of activity).
    """

    eye_height: float
    walk_speed: float
    bob: float
    step_hz: float
    turn_speed: float
    glance_rate: float
    glance_speed: float
    fixation_s: float
    pause_s: float
    drift: float
    tremor_mm: float
    tremor_deg: float
    jitter_mm: float
    jitter_deg: float
    second_half: tuple = (1.0, 1.0, 1.0, 1.0)

    def scaled(self, pause: float, glance: float, speed: float, intensity: float = 1.0) -> "MotionStyle":
        """This style with the activity factors of :attr:`second_half` applied."""
        return replace(self, pause_s=self.pause_s * pause, glance_rate=self.glance_rate * glance,
                       walk_speed=self.walk_speed * speed, tremor_mm=self.tremor_mm * intensity,
                       tremor_deg=self.tremor_deg * intensity, jitter_mm=self.jitter_mm * intensity,
                       jitter_deg=self.jitter_deg * intensity)

    def second(self) -> "MotionStyle":
        """The style of the recording's second half."""
        return self.scaled(*self.second_half)

    def to_json(self) -> dict:
        d = asdict(self)
        d["second_half"] = list(self.second_half)
        return d


def _style(high: bool, i: int) -> MotionStyle:
    """Participant ``i``'s style: a group template with fixed individual variations."""
    # individual multipliers, fixed so that every participant is recognisable
    var = np.array([1.00, 0.90, 1.12, 0.95, 1.06, 0.85, 1.15, 0.92, 1.04, 0.97, 1.10, 0.88])[i]
    shift = [(0.7, 1.3, 1.1, 1.25), (1.3, 0.8, 0.9, 0.8), (1.0, 1.5, 1.0, 1.1), (0.8, 1.0, 1.2, 0.9)][i % 4]
    if high:
        return MotionStyle(eye_height=1600 + 40 * var, walk_speed=1150 * var, bob=24 * var, step_hz=2.0,
                           turn_speed=220 * var, glance_rate=0.30 * var, glance_speed=250 * min(var, 1.12),
                           fixation_s=0.7, pause_s=4.0 / var, drift=35 * var, tremor_mm=2.0 * var,
                           tremor_deg=0.35 * var, jitter_mm=3.5 * var, jitter_deg=0.25 * var,
                           second_half=shift)
    return MotionStyle(eye_height=1580 + 40 * var, walk_speed=750 * var, bob=9 * var, step_hz=1.7,
                       turn_speed=120 * var, glance_rate=0.08 * var, glance_speed=140 * var,
                       fixation_s=1.2, pause_s=10.0 / var, drift=12 * var, tremor_mm=0.45 * var,
                       tremor_deg=0.12 * var, jitter_mm=0.6 * var, jitter_deg=0.08 * var,
                       second_half=shift)


#: Motion style of each synthetic participant.
STYLES = {f"P{i + 1:02d}": _style(f"P{i + 1:02d}" in HIGH_GROUP, i) for i in range(12)}


def look_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Camera-to-world rotations (N, 3, 3) of an upright head.

    ``yaw`` turns about world z from east (x) towards north (y), ``pitch`` raises the
    optical axis (negative: looking down), ``roll`` turns the image about the optical axis
    (radians). Columns are the camera's x (right), y (down) and z (forward) axes in world.
    """
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    f = np.stack([cp * cy, cp * sy, sp], axis=-1)
    right = np.stack([sy, -cy, np.zeros_like(yaw)], axis=-1)
    down = np.cross(f, right)
    cr, sr = np.cos(roll)[:, None], np.sin(roll)[:, None]
    x = cr * right + sr * down
    y = -sr * right + cr * down
    return np.stack([x, y, f], axis=-1)


def _min_jerk(n: int) -> np.ndarray:
    tau = np.linspace(0.0, 1.0, n + 1)[1:] if n > 0 else np.zeros(0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _transition_frames(delta: float, peak: float, minimum: int = 2) -> int:
    """Frames of a minimum-jerk move of size ``delta`` with the given peak speed (per s)."""
    return max(minimum, int(np.ceil(1.875 * abs(delta) / max(peak, 1e-9) * FPS)))


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _aim(xy: np.ndarray, z: float, target) -> tuple[float, float]:
    d = np.asarray(target, dtype=float) - np.array([xy[0], xy[1], z])
    return float(np.arctan2(d[1], d[0])), float(np.arctan2(d[2], np.hypot(d[0], d[1])))


class _Track:
    """Growing per-frame arrays of head position (mm) and gaze angles (rad)."""

    def __init__(self):
        self.xy, self.z, self.yaw, self.pitch, self.walking = [], [], [], [], []

    def add(self, xy, z, yaw, pitch, walking: bool):
        n = len(yaw)
        self.xy.append(np.broadcast_to(xy, (n, 2)))
        self.z.append(np.broadcast_to(z, (n,)))
        self.yaw.append(yaw)
        self.pitch.append(pitch)
        self.walking.append(np.full(n, walking))

    def __len__(self):
        return sum(len(y) for y in self.yaw)

    def last(self):
        return self.xy[-1][-1].copy(), float(self.z[-1][-1]), float(self.yaw[-1][-1]), float(self.pitch[-1][-1])

    def arrays(self, n: int):
        cat = lambda parts: np.concatenate(parts)[:n]  # noqa: E731
        return cat(self.xy), cat(self.z), np.unwrap(cat(self.yaw)), cat(self.pitch), cat(self.walking)


def _turn(track: _Track, xy, z, yaw0, pitch0, yaw1, pitch1, speed_deg: float):
    dyaw = float(_wrap(yaw1 - yaw0))
    n = _transition_frames(np.degrees(max(abs(dyaw), abs(pitch1 - pitch0))), speed_deg)
    s = _min_jerk(n)
    track.add(xy, z, yaw0 + dyaw * s, pitch0 + (pitch1 - pitch0) * s, False)
    return yaw0 + dyaw, pitch1


def _work(track: _Track, rng, kitchen: Kitchen, station, style: MotionStyle, z: float):
    """Working at a station: fixations near the target, drift, occasional fast glances."""
    xy = np.asarray(station.stand, dtype=float)
    duration = rng.gamma(2.0, style.pause_s / 2.0)
    n_total = max(int(duration * FPS), 5)
    _, _, yaw, pitch = track.last()
    start = len(track)
    others = [s for s in kitchen.stations if s.name != station.name]
    while len(track) - start < n_total:
        if rng.uniform() < style.glance_rate * style.fixation_s:
            other = others[rng.integers(len(others))]
            gy, gp = _aim(xy, z, other.target)
            y0, p0 = yaw, pitch
            yaw, pitch = _turn(track, xy, z, yaw, pitch, gy, gp, style.glance_speed * rng.uniform(0.7, 1.0))
            hold = max(int(rng.uniform(0.3, 1.2) * FPS), 1)
            track.add(xy, z, np.full(hold, yaw), np.full(hold, pitch), False)
            yaw, pitch = _turn(track, xy, z, yaw, pitch, y0, p0, style.glance_speed * rng.uniform(0.6, 1.0))
            continue
        target = np.asarray(station.target, float) + rng.normal(0, [180.0, 120.0, 60.0])
        gy, gp = _aim(xy, z, target)
        yaw, pitch = _turn(track, xy, z, yaw, pitch, gy, gp, 60.0 + 80.0 * rng.uniform())
        hold = max(int(rng.exponential(style.fixation_s) * FPS), 1)
        track.add(xy, z, np.full(hold, yaw), np.full(hold, pitch), False)


def _route(kitchen: Kitchen, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Polyline (K, 2) from ``a`` to ``b`` around the furniture (straight if free)."""
    def clear(p, q):
        t = np.linspace(0, 1, 40)[:, None]
        return kitchen.free(p + t * (q - p), margin=120.0).all()

    if clear(a, b):
        return np.stack([a, b])
    lo, hi = np.asarray(kitchen.room_lo[:2], float), np.asarray(kitchen.room_hi[:2], float)
    best, best_len = None, np.inf
    grid = [lo + (hi - lo) * np.array([u, v]) for u in np.linspace(0.15, 0.85, 8) for v in np.linspace(0.15, 0.85, 8)]
    for w in grid:
        if kitchen.free(w[None], 200.0)[0] and clear(a, w) and clear(w, b):
            length = np.linalg.norm(w - a) + np.linalg.norm(b - w)
            if length < best_len:
                best, best_len = w, length
    return np.stack([a, b]) if best is None else np.stack([a, best, b])


def _walk(track: _Track, rng, kitchen: Kitchen, target_station, style: MotionStyle, z: float):
    """Turn towards the way, walk the route with bob and sway, turn to the work surface."""
    xy0, _, yaw, pitch = track.last()
    path = _route(kitchen, xy0, np.asarray(target_station.stand, float))
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    length = seg_len.sum()
    if length < 1.0:
        return
    heading0 = float(np.arctan2(seg[0, 1], seg[0, 0]))
    yaw, pitch = _turn(track, xy0, z, yaw, pitch, heading0, np.radians(-12.0), style.turn_speed)
    n = _transition_frames(length, style.walk_speed, minimum=6)
    s = _min_jerk(n) * length
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    xy = path[k] + (s - cum[k])[:, None] * (seg[k] / seg_len[k, None])
    heading = np.unwrap(np.arctan2(seg[k, 1], seg[k, 0]))
    # smooth heading changes at waypoints over ~0.4 s
    w = max(int(0.4 * FPS), 1)
    heading = np.convolve(np.pad(heading, (w, w), mode="edge"), np.ones(2 * w + 1) / (2 * w + 1), "valid")
    heading = yaw + _wrap(heading - yaw)
    speed = np.gradient(s) * FPS / style.walk_speed
    t = np.arange(n) / FPS
    phase = 2 * np.pi * style.step_hz * t + rng.uniform(0, 2 * np.pi)
    bob = style.bob * speed * np.sin(phase)
    sway = 0.5 * style.bob * speed * np.sin(0.5 * phase)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    track.add(xy + sway[:, None] * normal, z + bob, heading + 0.004 * np.sin(0.5 * phase),
              np.radians(-12.0) + 0.003 * np.sin(phase), True)
    gy, gp = _aim(xy[-1], z, target_station.target)
    _turn(track, xy[-1], z, float(heading[-1]), float(np.radians(-12.0)), gy, gp, style.turn_speed)


def _band_noise(rng, n: int, sigma: float, low: float, high: float, dims: int) -> np.ndarray:
    """Gaussian noise (n, dims) band-limited to [low, high] Hz with standard deviation sigma."""
    if sigma <= 0 or n < 30:
        return np.zeros((n, dims))
    sos = butter(2, [low / (FPS / 2), min(high / (FPS / 2), 0.95)], btype="band", output="sos")
    x = sosfiltfilt(sos, rng.normal(size=(n, dims)), axis=0)
    return sigma * x / max(x.std(), 1e-12)


def _slow_noise(rng, n: int, sigma: float, cutoff: float, dims: int) -> np.ndarray:
    if sigma <= 0 or n < 30:
        return np.zeros((n, dims))
    sos = butter(2, cutoff / (FPS / 2), btype="low", output="sos")
    x = sosfiltfilt(sos, rng.normal(size=(n, dims)), axis=0)
    return sigma * x / max(x.std(), 1e-12)


def simulate_video(style: MotionStyle, kitchen: Kitchen, n: int, rng: np.random.Generator,
                   second_style: MotionStyle | None = None) -> dict:
    """Simulate ``n`` frames of head motion.

    Parameters
    ----------
    style : MotionStyle
        Style of the first part of the recording.
    kitchen : Kitchen
        The scene (stations and furniture).
    n : int
        Frames (at :data:`FPS`).
    rng : numpy.random.Generator
    second_style : MotionStyle, optional
        Style used once half of the frames are simulated.

    Returns
    -------
    dict
        ``R`` (n, 3, 3) camera-to-world rotations, ``c`` (n, 3) centres in mm,
        ``walking`` (n,) bool, ``angular_speed`` (n,) rad/frame of the clean motion.
    """
    track = _Track()
    stations = kitchen.stations
    station = stations[rng.integers(len(stations))]
    z = style.eye_height
    xy = np.asarray(station.stand, float)
    y0, p0 = _aim(xy, z, station.target)
    track.add(xy, z, np.array([y0]), np.array([p0]), False)
    while len(track) < n:
        current = style if (second_style is None or len(track) < n // 2) else second_style
        _work(track, rng, kitchen, station, current, z)
        nxt = stations[rng.integers(len(stations))]
        if nxt.name == station.name:
            nxt = stations[(stations.index(station) + 1) % len(stations)]
        _walk(track, rng, kitchen, nxt, current, z)
        station = nxt
    xy, zz, yaw, pitch, walking = track.arrays(n)
    clean_R = look_rotation(yaw, pitch, np.zeros(n))
    ang = np.zeros(n)
    ang[1:] = rotation_angle(clean_R[1:], clean_R[:-1], check=False)

    second = style if second_style is None else second_style
    late = (np.arange(n) >= n // 2)[:, None]

    def level(attr: str) -> np.ndarray:
        return np.where(late, getattr(second, attr), getattr(style, attr))

    drift = _slow_noise(rng, n, style.drift, 0.3, 3) * (~walking)[:, None]
    tremor = _band_noise(rng, n, 1.0, 6.0, 12.0, 3) * level("tremor_mm")
    jitter = rng.normal(size=(n, 3)) * level("jitter_mm")
    c = np.column_stack([xy, zz]) + drift + tremor + jitter
    ang_noise = (np.radians(level("tremor_deg")) * _band_noise(rng, n, 1.0, 6.0, 12.0, 3)
                 + rng.normal(size=(n, 3)) * np.radians(level("jitter_deg")))
    roll = 0.04 * np.gradient(yaw) * FPS / 5.0 + ang_noise[:, 2]
    R = look_rotation(yaw + ang_noise[:, 0], pitch + ang_noise[:, 1], roll)
    return {"R": R, "c": c, "walking": walking, "angular_speed": ang}
