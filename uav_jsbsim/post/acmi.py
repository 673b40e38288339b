"""Tacview ACMI 2.2 text (optionally zipped) of a run, and a reader of that format.

Written after Tacview's public "Technical Reference - ACMI flight recordings
2.2" (tacview.net/documentation/acmi): a two-line header
(``FileType=text/acmi/tacview``, ``FileVersion=2.2``), global properties on
object ``0`` (``ReferenceTime``, ``Title``, ``DataSource``...), then frames
``#<seconds after ReferenceTime>`` each followed by ``<hex id>,<prop>=<value>,...``
lines. Coordinates ``T=lon|lat|alt|roll|pitch|yaw``: degrees, metres, degrees;
roll positive right wing down, pitch positive nose up, yaw clockwise from true
north. The zipped flavour (``.zip.acmi``) is the same text as the only member of
a zip archive, which Tacview opens as is.

:func:`read_acmi` follows the same specification (not this writer): it parses
any ACMI 2.x text into objects' time histories, so tests can check files
against the log and the specification's own kinds of lines.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from uav_jsbsim.post.replay import Replay

__all__ = ["AcmiFile", "acmi_text", "read_acmi", "write_acmi"]

#: t = 0 of the simulation, as ACMI's ReferenceTime (a mission has no calendar date).
DEFAULT_REFERENCE_TIME = "2000-01-01T12:00:00Z"
#: First object id of the members, of the waypoints, of the obstacles (hex in the file).
MEMBER_ID0, WAYPOINT_ID0, OBSTACLE_ID0 = 0x100, 0x10000, 0x20000
COLOURS = ("Blue", "Red", "Green", "Orange", "Violet", "Cyan", "Yellow", "Grey")


def _escape(value: str) -> str:
    """Commas and line ends inside a value are escaped with a backslash (spec: "Text property")."""
    return value.replace("\\", "\\\\").replace(",", "\\,").replace("\n", "\\\n")


def _t(lon: float, lat: float, alt: float, *angles: float) -> str:
    # 1e-7 deg is 1.1 cm on the ground; 0.01 deg = 1.7e-4 rad
    text = f"T={lon:.7f}|{lat:.7f}|{alt:.2f}"
    return text + "".join(f"|{a:.2f}" for a in angles)


def acmi_text(replay: Replay, *, reference_time: str = DEFAULT_REFERENCE_TIME) -> str:
    """The whole ACMI 2.2 file of ``replay`` as text (one frame per logged time)."""
    out = io.StringIO()
    m = replay.mission
    out.write("FileType=text/acmi/tacview\nFileVersion=2.2\n")
    out.write(f"0,ReferenceTime={reference_time}\n")
    out.write(f"0,Title={_escape(m.name)}\n0,DataSource=uav_jsbsim\n")
    if m.description:
        out.write(f"0,Comments={_escape(' '.join(m.description.split()))}\n")
    out.write("#0\n")
    oid = WAYPOINT_ID0
    for wps in replay.waypoints:
        for w in wps:
            out.write(f"{oid:x},{_t(w.lon_deg, w.lat_deg, w.alt_m)},Type=Navaid+Static+Waypoint,"
                      f"Name={_escape(w.label)}\n")  # fmt: skip
            oid += 1
    for j, o in enumerate(replay.obstacles):
        out.write(f"{OBSTACLE_ID0 + j:x},{_t(o.lon_deg, o.lat_deg, o.alt_m)},Type=Ground+Static+Building,"
                  f"Name={_escape(o.label)},Radius={o.radius_m:g},Color=Red\n")  # fmt: skip
    # Frames: every logged time, each member's row at it (members log the same ticks).
    rows: dict[float, list[str]] = {}
    for i, tr in enumerate(replay.tracks):
        oid = MEMBER_ID0 + i
        first = (
            f",Name={_escape(tr.name)},Type=Air+FixedWing,Pilot={_escape(tr.name)},"
            f"Color={COLOURS[i % len(COLOURS)]},Group={_escape(m.name)}"
        )
        for k in range(len(tr.t_s)):
            line = f"{oid:x}," + _t(tr.lon_deg[k], tr.lat_deg[k], tr.alt_m[k], tr.roll_deg[k],
                                    tr.pitch_deg[k], tr.yaw_deg[k])  # fmt: skip
            rows.setdefault(round(float(tr.t_s[k]), 6), []).append(line + (first if k == 0 else ""))
    for t in sorted(rows):
        if t != 0.0:
            out.write(f"#{t:.6f}".rstrip("0").rstrip(".") + "\n")
        out.write("\n".join(rows[t]) + "\n")
    return out.getvalue()


def write_acmi(replay: Replay, path: str | Path, *, zipped: bool = False, **kwargs) -> Path:
    """Write ``replay`` as ACMI text at ``path`` (zipped: the text inside a zip archive); returns it."""
    p = Path(path)
    text = acmi_text(replay, **kwargs)
    if zipped:
        inner = p.name.removesuffix(".zip.acmi").removesuffix(".acmi") + ".txt.acmi"
        with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as z:
            # a fixed date: the same run gives the same bytes
            z.writestr(zipfile.ZipInfo(inner, date_time=(2000, 1, 1, 0, 0, 0)), text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


# -- reading ------------------------------------------------------------------------------------
@dataclass
class AcmiFile:
    """What :func:`read_acmi` found: header, global properties, objects' properties over time."""

    file_type: str
    version: str
    globals: dict[str, str] = field(default_factory=dict)
    #: object id -> its latest value of each property (T fields merged as the spec says)
    objects: dict[int, dict[str, str]] = field(default_factory=dict)
    #: object id -> [(time s, lon, lat, alt, roll, pitch, yaw)], None where a field was never given
    samples: dict[int, list[tuple]] = field(default_factory=dict)
    removed: dict[int, float] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)


def _split_unescaped(text: str, sep: str = ",") -> list[str]:
    parts, cur = [], []
    chars = iter(text)
    for c in chars:
        if c == sep:
            parts.append("".join(cur))
            cur = []
        else:  # an escaped character stands for itself (a trailing backslash for a backslash)
            cur.append(next(chars, c) if c == "\\" else c)
    parts.append("".join(cur))
    return parts


def _lines(text: str) -> list[str]:
    """Logical lines: a line ending in an (unescaped) backslash goes on on the next one."""
    out, cur = [], ""
    for raw in text.lstrip("\ufeff").splitlines():
        if raw.endswith("\\") and not raw.endswith("\\\\"):
            cur += raw[:-1] + "\n"
            continue
        out.append(cur + raw)
        cur = ""
    if cur:
        out.append(cur)
    return out


#: the T field counts the spec allows, and which of them are lon, lat, alt, roll, pitch, yaw
_T_LAYOUT = {3: (0, 1, 2, None, None, None), 5: (0, 1, 2, None, None, None),
             6: (0, 1, 2, 3, 4, 5), 9: (0, 1, 2, 3, 4, 5)}  # fmt: skip


def _merge_t(obj: dict, value: str) -> tuple:
    fields = value.split("|")
    if len(fields) not in _T_LAYOUT:
        raise ValueError(f"T= has {len(fields)} fields; ACMI 2.2 allows 3, 5, 6 or 9")
    layout = _T_LAYOUT[len(fields)]
    last = obj.setdefault("_t", [None] * 6)
    for k, j in enumerate(layout):
        if j is not None and fields[j] != "":  # an empty field keeps the previous value
            last[k] = float(fields[j])
    return tuple(last)


def read_acmi(source: str | Path | bytes) -> AcmiFile:
    """Parse ACMI 2.x text, a ``.acmi`` file or a zipped ``.zip.acmi`` file (path or bytes)."""
    if isinstance(source, bytes):
        raw = source
    elif isinstance(source, Path) or (isinstance(source, str) and "\n" not in source):
        raw = Path(source).read_bytes()
    else:
        raw = source.encode("utf-8")
    if raw[:2] == b"PK":
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            raw = z.read(z.namelist()[0])
    lines = _lines(raw.decode("utf-8"))
    if len(lines) < 2 or not lines[0].startswith("FileType=") or not lines[1].startswith("FileVersion="):
        raise ValueError("not ACMI: the first two lines must be FileType=... and FileVersion=...")
    f = AcmiFile(lines[0].partition("=")[2], lines[1].partition("=")[2])
    t = 0.0
    for line in lines[2:]:
        if not line.strip() or line.startswith("//"):
            continue
        if line.startswith("#"):
            t = float(line[1:])
            continue
        if line.startswith("-"):
            f.removed[int(line[1:], 16)] = t
            continue
        head, *props = _split_unescaped(line)
        oid = int(head, 16)
        if oid == 0:
            for p in props:
                key, _, value = p.partition("=")
                if key == "Event":
                    f.events.append((t, value))
                else:
                    f.globals[key] = value
            continue
        obj = f.objects.setdefault(oid, {})
        for p in props:
            key, _, value = p.partition("=")
            if key == "T":
                f.samples.setdefault(oid, []).append((t, *_merge_t(obj, value)))
            obj[key] = value
    return f
