"""Head motion of a person cooking: activities, per-participant styles, trajectory simulation.

A recording alternates between *working* at a kitchen station and *walking* to the next
one. What the head does while working depends on the activity the station affords
(:data:`ACTIVITIES`): chopping at a counter looks down at a small area and shifts gaze
slowly; stirring at the hob alternates between the pot and the counter; reaching into the
fridge moves the head in and out and scans shelves up and down; browsing the shelf sweeps
along it. Walking turns towards the way, walks with head bob and sway and turns to the work
surface on arrival. Rare fast *glances* to another station (up to ~240 deg/s, a fraction of
a second each) are the brief events that make the hardest frames. On top come a slow head
wobble, physiological tremor and per-frame registration jitter, which is what a
structure-from-motion reconstruction adds to a real trajectory; the jitter grows with the
head's angular speed, as registration degrades on blurred frames.

Every frame carries an activity label (the station activity's name, ``walk`` or
``glance``): metadata for analysis only, never an input of a model.

Each participant has a :class:`MotionStyle`. The styles are calibrated in physical units
against real recordings (docs/data.md, measured with :func:`egocp.data.motion_stats.motion_statistics`
at 30 frames/s): every participant's p90 angular speed lies within [0.5x, 2x] of a real
head-worn trajectory's (the Quest traj1 OptiTrack ground truth, 45.7 deg/s: 22.9-91.4 deg/s;
about 35-75 deg/s on the study's profiles and seeds), High participants move their heads at a
median 10-40 deg/s (p99 <= 300), Low ones at 4-20 deg/s, and the participants'
constant-velocity difficulty is ordered as in the paper (P06 hardest, then P08, then P07). The
fast frames come mostly from walking (the turn towards the way, heading changes at waypoints,
the turn to the work surface) and from glances, so the High template's turn speed and glance
rate set the p90; the amplitude (:data:`AMPLITUDE_MM`) sets the ordering. A recording's second
half uses a shifted style (``second_half``), so that the two halves can differ as real
recordings do.

Units: millimetres, radians inside (degrees in the style's attributes), frames at ``fps``
(30). Angles follow the camera convention of :func:`look_rotation` (OpenCV camera: x right,
y down, z forward; world z up).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from egocp.geometry import rotation_angle
from egocp.data.synthetic.scene import Kitchen

__all__ = ["MotionStyle", "Activity", "ACTIVITIES", "STYLES", "HIGH_GROUP", "simulate_video", "look_rotation",
           "FPS", "activity_of", "WALK", "GLANCE"]

FPS = 30.0

#: The paper's High-motion participants (the rest are Low).
HIGH_GROUP = ("P01", "P06", "P07", "P08", "P10", "P12")

#: Activity labels of the frames spent walking between stations and glancing elsewhere.
WALK, GLANCE = "walk", "glance"


@dataclass(frozen=True)
class Activity:
    """What the head does while working at one kind of station.

    Attributes
    ----------
    name : the per-frame label.
    spread : standard deviation (mm) of the gaze targets around the station's target, (x, y, z).
    fixation_s : mean time between gaze shifts (s).
    shift_speed : peak speed of a gaze shift (deg/s) for a style of unit ``tempo``.
    lean : standard deviation of the slow head translation while working (mm): leaning in,
        reaching, bending over the sink.
    duration : factor on the style's mean time at a station.
    weight : how often the station is chosen as the next one (relative).
    pursuit : standard deviation (deg/s) of the slow, steady head turn while fixating
        (following the hands, scanning a shelf) for a style of unit ``tempo``.
    """

    name: str
    spread: tuple
    fixation_s: float
    shift_speed: float
    lean: float
    duration: float = 1.0
    weight: float = 1.0
    pursuit: float = 8.0


#: Activity of each station of :func:`~egocp.data.synthetic.scene.default_kitchen`.
ACTIVITIES = {
    "counter_left": Activity("chopping", (90.0, 60.0, 20.0), 1.6, 45.0, 12.0, 1.3, 3.0, 6.0),
    "stove": Activity("stirring", (220.0, 120.0, 50.0), 0.9, 70.0, 25.0, 1.0, 3.0, 10.0),
    "sink": Activity("washing", (150.0, 80.0, 30.0), 1.1, 55.0, 30.0, 1.0, 2.5, 8.0),
    "fridge": Activity("fridge", (260.0, 120.0, 380.0), 0.6, 95.0, 60.0, 0.6, 1.5, 12.0),
    "west_counter": Activity("shelf", (60.0, 420.0, 150.0), 0.7, 80.0, 20.0, 0.8, 1.5, 15.0),
    "table": Activity("table", (260.0, 160.0, 20.0), 2.0, 40.0, 10.0, 1.2, 1.5, 5.0),
    "blank_wall": Activity("wall", (120.0, 120.0, 120.0), 2.2, 35.0, 8.0, 0.3, 0.25, 3.0),
}
_DEFAULT_ACTIVITY = Activity("work", (150.0, 100.0, 50.0), 1.0, 60.0, 15.0)


def activity_of(station) -> Activity:
    """The :class:`Activity` of a station (by name; unknown stations get a generic one)."""
    return ACTIVITIES.get(station.name, replace(_DEFAULT_ACTIVITY, name=f"work_{station.name}"))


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
    tempo : factor on the activities' gaze-shift speeds.
    glance_rate : fast glances to another station per second of work.
    glance_speed : peak speed of those glances (deg/s; up to about 240).
    fixation_scale : factor on the activities' fixation times.
    pause_s : mean time spent working at a station (s).
    lean_scale : factor on the activities' head translation while working.
    wobble_deg : slow (below ~1 Hz) head wobble, standard deviation (deg).
    sway_mm : body and head sway (0.4-2 Hz) of the camera centre, standard deviation (mm): the
        part of the motion whose changes are not announced by the current speed.
    tremor_mm, tremor_deg : physiological tremor (6-12 Hz), standard deviation.
    jitter_mm, jitter_deg : per-frame registration jitter at rest, standard deviation; it
        grows by ``1 + speed / 150 deg/s`` with the head's angular speed (blurred frames).
    second_half : factors applied to ``pause_s``, ``glance_rate``, ``walk_speed`` and to
        the sway, tremor and jitter in the recording's second half (a change of activity).
    """

    eye_height: float
    walk_speed: float
    bob: float
    step_hz: float
    turn_speed: float
    tempo: float
    glance_rate: float
    glance_speed: float
    fixation_scale: float
    pause_s: float
    lean_scale: float
    wobble_deg: float
    sway_mm: float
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
                       jitter_deg=self.jitter_deg * intensity, sway_mm=self.sway_mm * intensity)

    def second(self) -> "MotionStyle":
        """The style of the recording's second half."""
        return self.scaled(*self.second_half)

    def to_json(self) -> dict:
        d = asdict(self)
        d["second_half"] = list(self.second_half)
        return d


#: Per-participant motion intensity: scales head-turn and gaze-shift speeds, walking speed,
#: head bob, lean and glances around the group's template.
INTENSITY = {"P01": 0.85, "P02": 0.75, "P03": 0.95, "P04": 0.65, "P05": 1.10, "P06": 1.10,
             "P07": 1.00, "P08": 1.00, "P09": 0.85, "P10": 0.90, "P11": 1.20, "P12": 0.80}

#: Per-participant amplitude (mm) of the motion that the current speed does not announce: body
#: and head sway (standard deviation ``2 * a``) and registration jitter at rest (``a / 4`` per
#: axis). With the walks and gaze shifts it sets the const-vel score at short horizons and is
#: what orders the participants as in the paper: P06 > P08 > P07 > the other High > twice
#: every Low one.
AMPLITUDE_MM = {"P01": 2.70, "P02": 0.45, "P03": 0.75, "P04": 0.35, "P05": 0.55, "P06": 7.60,
                "P07": 3.70, "P08": 5.20, "P09": 0.50, "P10": 3.30, "P11": 0.75, "P12": 2.90}

#: Second-half shifts (pause, glance rate, walk speed, tremor/jitter), cycling over participants.
_SHIFTS = [(0.7, 1.3, 1.1, 1.25), (1.3, 0.8, 0.9, 0.8), (1.0, 1.5, 1.0, 1.1), (0.8, 1.0, 1.2, 0.9)]


def _style(pid: str) -> MotionStyle:
    """Participant ``pid``'s style: its group's template, its intensity and its amplitude."""
    i = int(pid[1:]) - 1
    a, j = INTENSITY[pid], AMPLITUDE_MM[pid]
    shift = _SHIFTS[i % 4]
    if pid in HIGH_GROUP:
        return MotionStyle(eye_height=1600 + 40 * a, walk_speed=1000 + 200 * a, bob=14 * a, step_hz=2.0,
                           turn_speed=55 + 20 * a, tempo=0.55 + 0.2 * a, glance_rate=0.02 * a,
                           glance_speed=min(150 + 50 * a, 240), fixation_scale=1.0 / (0.8 + 0.2 * a),
                           pause_s=8.0, lean_scale=1.0 + 0.8 * a, wobble_deg=2.0 + 0.8 * a, sway_mm=2.0 * j,
                           tremor_mm=0.3 * a, tremor_deg=0.03 * a, jitter_mm=0.25 * j, jitter_deg=0.0125 * j,
                           second_half=shift)
    return MotionStyle(eye_height=1580 + 40 * a, walk_speed=600 + 150 * a, bob=5 * a, step_hz=1.7,
                       turn_speed=40 + 20 * a, tempo=0.75 + 0.25 * a, glance_rate=0.012 * a,
                       glance_speed=90 + 40 * a, fixation_scale=1.5, pause_s=22.0, lean_scale=0.4 * a,
                       wobble_deg=0.8 + 0.4 * a, sway_mm=2.0 * j, tremor_mm=0.1 * a, tremor_deg=0.012 * a,
                       jitter_mm=0.25 * j, jitter_deg=0.015 * j, second_half=shift)


#: Motion style of each synthetic participant.
STYLES = {f"P{i + 1:02d}": _style(f"P{i + 1:02d}") for i in range(12)}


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
    """Growing per-frame arrays of head position (mm), gaze angles (rad) and labels."""

    def __init__(self):
        self.xy, self.z, self.yaw, self.pitch, self.walking = [], [], [], [], []
        self.label, self.lean = [], []

    def add(self, xy, z, yaw, pitch, label: str, lean: float = 0.0):
        n = len(yaw)
        self.xy.append(np.broadcast_to(xy, (n, 2)))
        self.z.append(np.broadcast_to(z, (n,)))
        self.yaw.append(yaw)
        self.pitch.append(pitch)
        self.walking.append(np.full(n, label == WALK))
        self.label.append(np.full(n, label, dtype=object))
        self.lean.append(np.full(n, float(lean)))

    def __len__(self):
        return sum(len(y) for y in self.yaw)

    def last(self):
        return self.xy[-1][-1].copy(), float(self.z[-1][-1]), float(self.yaw[-1][-1]), float(self.pitch[-1][-1])

    def arrays(self, n: int):
        cat = lambda parts: np.concatenate(parts)[:n]  # noqa: E731
        return (cat(self.xy), cat(self.z), np.unwrap(cat(self.yaw)), cat(self.pitch), cat(self.walking),
                cat(self.label), cat(self.lean))


def _turn(track: _Track, xy, z, yaw0, pitch0, yaw1, pitch1, speed_deg: float, label: str, lean: float = 0.0):
    dyaw = float(_wrap(yaw1 - yaw0))
    n = _transition_frames(np.degrees(max(abs(dyaw), abs(pitch1 - pitch0))), speed_deg)
    s = _min_jerk(n)
    track.add(xy, z, yaw0 + dyaw * s, pitch0 + (pitch1 - pitch0) * s, label, lean)
    return yaw0 + dyaw, pitch1


def _work(track: _Track, rng, kitchen: Kitchen, station, style: MotionStyle, z: float):
    """Working at a station: the activity's fixations and gaze shifts, rare fast glances."""
    act = activity_of(station)
    xy = np.asarray(station.stand, dtype=float)
    duration = rng.gamma(2.0, style.pause_s * act.duration / 2.0)
    n_total = max(int(duration * FPS), 5)
    _, _, yaw, pitch = track.last()
    start = len(track)
    others = [s for s in kitchen.stations if s.name != station.name]
    lean = act.lean * style.lean_scale
    fixation = act.fixation_s * style.fixation_scale
    while len(track) - start < n_total:
        if others and rng.uniform() < style.glance_rate * fixation:
            other = others[rng.integers(len(others))]
            gy, gp = _aim(xy, z, other.target)
            y0, p0 = yaw, pitch
            yaw, pitch = _turn(track, xy, z, yaw, pitch, gy, gp, style.glance_speed * rng.uniform(0.7, 1.0),
                               GLANCE, lean)
            hold = max(int(rng.uniform(0.2, 0.6) * FPS), 1)
            track.add(xy, z, np.full(hold, yaw), np.full(hold, pitch), GLANCE, lean)
            yaw, pitch = _turn(track, xy, z, yaw, pitch, y0, p0, style.glance_speed * rng.uniform(0.6, 1.0),
                               GLANCE, lean)
            continue
        target = np.asarray(station.target, float) + rng.normal(0, act.spread)
        gy, gp = _aim(xy, z, target)
        speed = act.shift_speed * style.tempo * rng.uniform(0.6, 1.4)
        yaw, pitch = _turn(track, xy, z, yaw, pitch, gy, gp, speed, act.name, lean)
        hold = max(int(rng.exponential(fixation) * FPS), 1)
        drift = np.radians(rng.normal(0.0, act.pursuit * style.tempo, size=2)) / FPS  # rad per frame
        t = np.arange(1, hold + 1)
        track.add(xy, z, yaw + drift[0] * t, pitch + 0.5 * drift[1] * t, act.name, lean)
        yaw, pitch = yaw + drift[0] * hold, pitch + 0.5 * drift[1] * hold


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
    yaw, pitch = _turn(track, xy0, z, yaw, pitch, heading0, WALK_PITCH, style.turn_speed, WALK)
    n = _transition_frames(length, style.walk_speed, minimum=6)
    s = _min_jerk(n) * length
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    xy = path[k] + (s - cum[k])[:, None] * (seg[k] / seg_len[k, None])
    heading = np.unwrap(np.arctan2(seg[k, 1], seg[k, 0]))
    # smooth heading changes at waypoints over ~0.8 s
    w = max(int(0.8 * FPS), 1)
    heading = np.convolve(np.pad(heading, (w, w), mode="edge"), np.ones(2 * w + 1) / (2 * w + 1), "valid")
    heading = yaw + _wrap(heading - yaw)
    speed = np.gradient(s) * FPS / style.walk_speed
    t = np.arange(n) / FPS
    phase = 2 * np.pi * style.step_hz * t + rng.uniform(0, 2 * np.pi)
    bob = style.bob * speed * np.sin(phase)
    sway = 0.5 * style.bob * speed * np.sin(0.5 * phase)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    track.add(xy + sway[:, None] * normal, z + bob, heading + 0.004 * np.sin(0.5 * phase),
              WALK_PITCH + 0.003 * np.sin(phase), WALK)
    gy, gp = _aim(xy[-1], z, target_station.target)
    _turn(track, xy[-1], z, float(heading[-1]), float(WALK_PITCH), gy, gp, style.turn_speed, WALK)


def _band_noise(rng, n: int, sigma: float, low: float, high: float, dims: int) -> np.ndarray:
    """Gaussian noise (n, dims) band-limited to [low, high] Hz with standard deviation sigma."""
    from scipy.signal import butter, sosfiltfilt   # here: scipy.signal takes ~2 s to import

    if sigma <= 0 or n < 30:
        return np.zeros((n, dims))
    sos = butter(2, [low / (FPS / 2), min(high / (FPS / 2), 0.95)], btype="band", output="sos")
    x = sosfiltfilt(sos, rng.normal(size=(n, dims)), axis=0)
    return sigma * x / max(x.std(), 1e-12)


def _slow_noise(rng, n: int, sigma: float, cutoff: float, dims: int) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt

    if sigma <= 0 or n < 30:
        return np.zeros((n, dims))
    sos = butter(2, cutoff / (FPS / 2), btype="low", output="sos")
    x = sosfiltfilt(sos, rng.normal(size=(n, dims)), axis=0)
    return sigma * x / max(x.std(), 1e-12)


def _smooth(x: np.ndarray, frames: int) -> np.ndarray:
    """Moving average over ``frames`` (edges repeated): soft on/off of a per-frame level."""
    if frames <= 1 or len(x) < 2:
        return x
    w = int(frames) | 1
    return np.convolve(np.pad(x, (w // 2, w // 2), mode="edge"), np.ones(w) / w, "valid")


#: Gaze pitch while walking (rad): people look at the floor a few steps ahead.
WALK_PITCH = np.radians(-25.0)

#: Camera centre relative to the neck pivot, in camera axes (x right, y down, z forward), mm:
#: above and in front of the pivot, so head turns swing the camera on a lever arm.
NECK_LEVER_MM = (0.0, -100.0, 90.0)

#: Angular speed (deg/s) at which the registration jitter has doubled.
JITTER_KNEE_DEG_S = 150.0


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
        ``walking`` (n,) bool, ``activity`` (n,) str labels (:data:`ACTIVITIES` names,
        :data:`WALK`, :data:`GLANCE`), ``angular_speed`` (n,) rad/frame of the clean motion.
    """
    track = _Track()
    stations = kitchen.stations
    weight = np.array([activity_of(s).weight for s in stations], dtype=float)
    station = stations[rng.choice(len(stations), p=weight / weight.sum())]
    z = style.eye_height
    xy = np.asarray(station.stand, float)
    y0, p0 = _aim(xy, z, station.target)
    track.add(xy, z, np.array([y0]), np.array([p0]), activity_of(station).name)
    while len(track) < n:
        current = style if (second_style is None or len(track) < n // 2) else second_style
        _work(track, rng, kitchen, station, current, z)
        others = weight * np.array([s.name != station.name for s in stations])
        nxt = stations[rng.choice(len(stations), p=others / others.sum())]
        _walk(track, rng, kitchen, nxt, current, z)
        station = nxt
    xy, zz, yaw, pitch, walking, label, lean = track.arrays(n)
    clean_R = look_rotation(yaw, pitch, np.zeros(n))
    ang = np.zeros(n)
    ang[1:] = rotation_angle(clean_R[1:], clean_R[:-1], check=False)

    second = style if second_style is None else second_style
    late = (np.arange(n) >= n // 2)[:, None]

    def level(attr: str) -> np.ndarray:
        return np.where(late, getattr(second, attr), getattr(style, attr))

    working = _smooth((~walking).astype(float), int(0.5 * FPS))[:, None]
    lean_level = _smooth(lean, int(0.7 * FPS))[:, None]
    lean_motion = _slow_noise(rng, n, 1.0, 0.5, 3) * lean_level * np.array([1.0, 1.0, 0.6])
    wobble = np.radians(style.wobble_deg) * _slow_noise(rng, n, 1.0, 0.8, 3) * (0.4 + 0.6 * working)
    speed_factor = (1.0 + np.degrees(ang) * FPS / JITTER_KNEE_DEG_S)[:, None]
    tremor = _band_noise(rng, n, 1.0, 6.0, 12.0, 3) * level("tremor_mm")
    jitter = rng.normal(size=(n, 3)) * level("jitter_mm") * speed_factor
    # the head turns about the neck, not about the camera: the camera sits NECK_LEVER_MM
    # (camera x, y, z) from the pivot, so every head rotation also moves the camera centre
    roll_head = 0.04 * np.gradient(yaw) * FPS / 5.0 + wobble[:, 2]
    R_head = look_rotation(yaw + wobble[:, 0], pitch + wobble[:, 1], roll_head)
    pivot = np.column_stack([xy, zz + NECK_LEVER_MM[1]])  # the camera, not the neck, at eye height
    sway = _band_noise(rng, n, 1.0, 0.4, 2.0, 3) * level("sway_mm") * np.array([1.0, 1.0, 0.5])
    c = pivot + R_head @ np.asarray(NECK_LEVER_MM) + lean_motion + sway + tremor + jitter
    ang_noise = (np.radians(level("tremor_deg")) * _band_noise(rng, n, 1.0, 6.0, 12.0, 3)
                 + rng.normal(size=(n, 3)) * np.radians(level("jitter_deg")) * speed_factor + wobble)
    roll = 0.04 * np.gradient(yaw) * FPS / 5.0 + ang_noise[:, 2]
    R = look_rotation(yaw + ang_noise[:, 0], pitch + ang_noise[:, 1], roll)
    return {"R": R, "c": c, "walking": walking, "activity": label.astype(str), "angular_speed": ang}
