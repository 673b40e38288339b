"""Locate the files the package ships: the JSBSim root (with ``aircraft/``) and planet files.

The project keeps the aircraft in the top-level ``aircraft/`` folder of the
repository (the single source of truth). ``pyproject.toml`` maps that folder into
the installed package as ``uav_jsbsim/aircraft`` so that a plain ``pip install .``
finds it too. Everything goes through :func:`jsbsim_root`; nothing else in the
package builds a path to the aircraft.
"""

from __future__ import annotations

import os
from pathlib import Path

from uav_jsbsim.errors import UserError

_PKG_DIR = Path(__file__).resolve().parent

#: Environment variable that points at another JSBSim root (a folder holding
#: ``aircraft/<name>/<name>.xml``), e.g. to fly a user's own airframe.
ROOT_ENV = "UAV_JSBSIM_ROOT"


def jsbsim_root() -> Path:
    """Return the JSBSim root directory: the folder that contains ``aircraft/``.

    Search order: ``$UAV_JSBSIM_ROOT``; the installed package
    (``uav_jsbsim/aircraft``, a non-editable install); the source checkout
    (``<repo>/aircraft``, an editable install or a plain clone).
    """
    env = os.environ.get(ROOT_ENV)
    if env:
        root = Path(env).expanduser().resolve()
        if not (root / "aircraft").is_dir():
            raise UserError(
                f"${ROOT_ENV}={env} has no 'aircraft/' folder; point it at a JSBSim root "
                "that contains aircraft/<name>/<name>.xml, or unset it."
            )
        return root
    # Installed wheel: the aircraft folder was copied to uav_jsbsim/aircraft, so
    # the package directory itself is the JSBSim root.
    if (_PKG_DIR / "aircraft").is_dir():
        return _PKG_DIR
    repo = _PKG_DIR.parent
    if (repo / "aircraft").is_dir():
        return repo
    raise UserError(  # pragma: no cover - only a broken install gets here
        "cannot find the 'aircraft/' folder next to the package; reinstall uav-jsbsim "
        f"or set ${ROOT_ENV} to a JSBSim root."
    )


def available_aircraft() -> list[str]:
    """Names of the aircraft under the JSBSim root (``aircraft/<name>/<name>.xml``)."""
    base = jsbsim_root() / "aircraft"
    return sorted(p.name for p in base.iterdir() if (p / f"{p.name}.xml").is_file())


def aircraft_file(name: str) -> Path:
    """Path of ``aircraft/<name>/<name>.xml``; a clear error if there is none."""
    path = jsbsim_root() / "aircraft" / name / f"{name}.xml"
    if not path.is_file():
        known = ", ".join(available_aircraft()) or "none"
        raise UserError(
            f"unknown aircraft '{name}': no file {path}. Known aircraft: {known}. "
            "Check the aircraft name, or add aircraft/<name>/<name>.xml."
        )
    return path


def missions_dir() -> Path:
    """Folder of the shipped mission files (installed package or source checkout)."""
    for d in (_PKG_DIR / "missions", _PKG_DIR.parent / "missions"):
        if d.is_dir():
            return d
    raise UserError("cannot find the shipped missions folder; reinstall uav-jsbsim")  # pragma: no cover


def planet_file(name: str) -> Path:
    """Path of a planet definition shipped in ``uav_jsbsim/data``."""
    path = _PKG_DIR / "data" / f"{name}.xml"
    if not path.is_file():
        raise UserError(f"unknown planet file '{name}' (looked for {path})")  # pragma: no cover
    return path
