"""KML 2.2 (Google Earth) of a run: one ``gx:Track`` per member, the waypoints and the obstacles.

Written with the standard library's ``xml.etree`` rather than simplekml or
fastkml: the file needs four element kinds (Folder, Placemark with Point,
Polygon and gx:Track), the writer is some sixty lines, and the package keeps
no extra run-time dependency for it (fastkml reads the files back in the
tests, as an independent parser). Elements follow the OGC KML 2.2 standard and
Google's ``gx`` extension (``gx:Track``: ``when`` time stamps, then as many
``gx:coord`` "lon lat alt" entries).

Altitudes are ``absolute`` (above the ellipsoid / MSL, see
:mod:`uav_jsbsim.post.replay`); an obstacle is its centre and a horizontal
circle of its safety radius at the centre's altitude.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from datetime import datetime, timedelta
from pathlib import Path

from uav_jsbsim.post.replay import Point, Replay

__all__ = ["kml_tree", "write_kml"]

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
ET.register_namespace("", KML_NS)
ET.register_namespace("gx", GX_NS)
#: KML colours are aabbggrr
_COLOURS = ("ffff7f1f", "ff0e7fff", "ff2ca02c", "ff2827d6", "ffbd6794", "ff4b568c", "ffc277e3", "ff7f7f7f")


def _sub(parent: ET.Element, tag: str, text: str | None = None, ns: str = KML_NS) -> ET.Element:
    e = ET.SubElement(parent, f"{{{ns}}}{tag}")
    if text is not None:
        e.text = text
    return e


def _placemark(folder: ET.Element, name: str, style: str, tag: str, ns: str = KML_NS) -> ET.Element:
    """A named, styled Placemark in ``folder`` and its geometry element ``tag`` (absolute altitudes)."""
    pm = _sub(folder, "Placemark")
    _sub(pm, "name", name)
    _sub(pm, "styleUrl", style)
    geometry = _sub(pm, tag, ns=ns)
    _sub(geometry, "altitudeMode", "absolute")
    return geometry


def _point(folder: ET.Element, p: Point, style: str) -> None:
    pt = _placemark(folder, p.label, style, "Point")
    _sub(pt, "coordinates", f"{p.lon_deg:.8f},{p.lat_deg:.8f},{p.alt_m:.2f}")


def _circle(folder: ET.Element, o: Point, n: int = 72) -> None:
    """The safety radius as a horizontal circle (small-distance offsets on the sphere, plenty here)."""
    poly = _placemark(folder, f"{o.label} safety radius {o.radius_m:g} m", "#obstacle", "Polygon")
    ring = _sub(_sub(poly, "outerBoundaryIs"), "LinearRing")
    r_earth = 6371008.8  # mean radius: the circle is a picture, 0.3 % is well below a line's width
    pts = []
    for k in range(n + 1):
        a = 2 * math.pi * (k % n) / n
        dlat = math.degrees(o.radius_m * math.cos(a) / r_earth)
        dlon = math.degrees(o.radius_m * math.sin(a) / (r_earth * math.cos(math.radians(o.lat_deg))))
        pts.append(f"{o.lon_deg + dlon:.8f},{o.lat_deg + dlat:.8f},{o.alt_m:.2f}")
    _sub(ring, "coordinates", " ".join(pts))


def _styles(doc: ET.Element, n_members: int) -> None:
    for i in range(n_members):
        st = _sub(doc, "Style")
        st.set("id", f"member{i}")
        ls = _sub(st, "LineStyle")
        _sub(ls, "color", _COLOURS[i % len(_COLOURS)])
        _sub(ls, "width", "3")
    for sid, colour in (("waypoint", "ff00ffff"), ("obstacle", "ff0000ff")):
        st = _sub(doc, "Style")
        st.set("id", sid)
        _sub(_sub(st, "IconStyle"), "color", colour)
        _sub(_sub(st, "LineStyle"), "color", colour)
        poly = _sub(st, "PolyStyle")
        _sub(poly, "color", "400000ff")


def kml_tree(replay: Replay, *, reference_time: str = "2000-01-01T12:00:00Z") -> ET.ElementTree:
    """The KML document of ``replay``; track times are ``reference_time`` + the log's t_s."""
    t0 = datetime.fromisoformat(reference_time.replace("Z", "+00:00"))
    root = ET.Element(f"{{{KML_NS}}}kml")
    doc = _sub(root, "Document")
    _sub(doc, "name", replay.mission.name)
    if replay.mission.description:
        _sub(doc, "description", " ".join(replay.mission.description.split()))
    _styles(doc, len(replay.tracks))
    members = _sub(doc, "Folder")
    _sub(members, "name", "members")
    for i, tr in enumerate(replay.tracks):
        track = _placemark(members, tr.name, f"#member{i}", "Track", GX_NS)
        for t in tr.t_s:
            stamp = t0 + timedelta(seconds=float(t))
            _sub(track, "when", stamp.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z")
        for k in range(len(tr.t_s)):
            _sub(track, "coord", f"{tr.lon_deg[k]:.8f} {tr.lat_deg[k]:.8f} {tr.alt_m[k]:.2f}", ns=GX_NS)
    if any(replay.waypoints):
        wf = _sub(doc, "Folder")
        _sub(wf, "name", "waypoints")
        for wps in replay.waypoints:
            for w in wps:
                _point(wf, w, "#waypoint")
    if replay.obstacles:
        of = _sub(doc, "Folder")
        _sub(of, "name", "obstacles")
        for o in replay.obstacles:
            _point(of, o, "#obstacle")
            if o.radius_m > 0:
                _circle(of, o)
    ET.indent(root, space=" ")
    return ET.ElementTree(root)


def write_kml(replay: Replay, path: str | Path, **kwargs) -> Path:
    """Write ``replay`` as a KML file at ``path``; returns it."""
    p = Path(path)
    kml_tree(replay, **kwargs).write(p, encoding="UTF-8", xml_declaration=True)
    return p
