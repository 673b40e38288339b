"""Broken variants of the shipped aircraft file, shared by the XML and fuzz tests.

Each case: (bytes of the file, a fragment the one-line error must contain).
"""

from pathlib import Path

from uav_jsbsim.paths import aircraft_file

GOOD = aircraft_file("aerosonde").read_bytes()


def _swap(old: str, new: str) -> bytes:
    text = GOOD.decode()
    assert old in text, old
    return text.replace(old, new, 1).encode()


ELEVATOR_CLIP = """<pure_gain name="fcs/elevator-pos-rad">
        <input>fcs/elevator-cmd-rad</input>
        <gain>1.0</gain>
        <clipto> <min> -0.5236 </min> <max> 0.5236 </max> </clipto>"""

BAD_AIRCRAFT = {
    "non-numeric coefficient": (
        _swap('<property value="-38.21">aero/coef/Cm_q', '<property value="lots">aero/coef/Cm_q'),
        "the value of <property>aero/coef/Cm_q</property> is 'lots', not a number",
    ),
    "NaN coefficient": (
        _swap('<property value="-38.21">aero/coef/Cm_q', '<property value="nan">aero/coef/Cm_q'),
        "<property>aero/coef/Cm_q</property> is 'nan'",
    ),
    "clipto without min": (
        _swap(ELEVATOR_CLIP, ELEVATOR_CLIP.replace("<min> -0.5236 </min> ", "")),
        "the <clipto> of fcs/elevator-pos-rad has no <min>; give both <min> and <max> (rad)",
    ),
    "clipto min is a property": (
        _swap(ELEVATOR_CLIP, ELEVATOR_CLIP.replace("-0.5236", "fcs/lower-limit")),
        "<clipto><min> of fcs/elevator-pos-rad is 'fcs/lower-limit', not a number",
    ),
    "clipto min above max": (
        _swap(ELEVATOR_CLIP, ELEVATOR_CLIP.replace("-0.5236", "0.9")),
        "has <min> 0.9 not below <max> 0.5236",
    ),
    "malformed XML": (GOOD[: len(GOOD) // 2], "not well-formed XML"),
    "not UTF-8": (
        _swap("Aerosonde-class small UAV", "A\xe9rosonde").decode().encode("latin-1"),
        "not well-formed",
    ),
    "empty file": (b"", "not well-formed XML"),
    "missing mass": (_swap('<emptywt unit="KG"> 11.0 </emptywt>', ""), "missing <emptywt>"),
    "negative mass": (
        _swap('<emptywt unit="KG"> 11.0 </emptywt>', '<emptywt unit="KG"> -11.0 </emptywt>'),
        "<emptywt> is -11; it must be > 0",
    ),
    "unknown unit": (
        _swap('<emptywt unit="KG">', '<emptywt unit="STONE">'),
        "<emptywt> has unit 'STONE'; use one of",
    ),
    "missing coefficient": (
        _swap('<property value="-38.21">aero/coef/Cm_q</property>', ""),
        "lacks coefficient(s) Cm_q",
    ),
    "duplicate coefficient": (
        _swap(
            '<property value="-38.21">aero/coef/Cm_q</property>',
            '<property value="-38.21">aero/coef/Cm_q</property>'
            '<property value="1">aero/other/Cm_q</property>',
        ),
        "coefficient 'Cm_q' is declared twice",
    ),
    "no aerodynamics": (
        GOOD.replace(b"<aerodynamics>", b"<aerodynamix>").replace(b"</aerodynamics>", b"</aerodynamix>"),
        "lacks <aerodynamics>",
    ),
    "not an aircraft": (b"<?xml version='1.0'?><html><body/></html>", "the root element is <html>"),
    # JSBSim itself crashes on these (segmentation fault; std::terminate): refused all the same.
    "unknown function operation": (
        _swap("<aerodynamics>", '<aerodynamics>\n<function name="aero/x"><bogus/></function>'),
        "JSBSim crashed (signal 11) (JSBSim said: Bad operation <bogus>",
    ),
    "unknown property": (
        _swap("<property>aero/coef/Cm_q</property>", "<property>aero/coef/NOPE_q</property>"),
        "The property aero/coef/NOPE_q does not exist",
    ),
}


#: Cases the parser accepts and JSBSim dies on (the twin does not run the file's functions).
JSBSIM_ONLY = frozenset(("unknown function operation", "unknown property"))


def make_root(tmp: Path, content: bytes, name: str = "broken") -> Path:
    """A JSBSim root holding aircraft/<name>/<name>.xml with ``content``; returns the root."""
    d = tmp / "aircraft" / name
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.xml").write_bytes(content)
    return tmp
