"""The compile switch, its cache key and the shared scalar helpers (uav_jsbsim.kernels)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uav_jsbsim.kernels import _remembered_cache_key, cache_key
from uav_jsbsim.kernels.scalar import clip, norm2, norm3, sign, wrap_pi


def _tree(tmp_path: Path) -> Path:
    """A tiny package: a kernel file importing a constants module, and an unrelated module."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "consts.py").write_text("G = 9.80665\n")
    (pkg / "sub" / "law.py").write_text("from ..consts import G\n\n@kernel\ndef f(x):\n    return G * x\n")
    (pkg / "cli.py").write_text("print('hello')\n")
    return pkg


def test_cache_key_follows_the_kernels_and_what_they_import(tmp_path):
    pkg = _tree(tmp_path)
    first = cache_key(pkg)
    assert cache_key(pkg) == first  # deterministic
    (pkg / "cli.py").write_text("print('changed, but no kernel reads it')\n")
    assert cache_key(pkg) == first
    (pkg / "consts.py").write_text("G = 9.81\n")  # a constant a kernel freezes in
    second = cache_key(pkg)
    assert second != first
    (pkg / "sub" / "law.py").write_text(
        "from ..consts import G\n\n@kernel\ndef f(x):\n    return 2 * G * x\n"
    )
    assert cache_key(pkg) not in (first, second)


def test_cache_key_follows_absolute_imports(tmp_path):
    pkg = _tree(tmp_path)
    (pkg / "sub" / "law.py").write_text("from pkg.consts import G\n\n@kernel\ndef f(x):\n    return G * x\n")
    first = cache_key(pkg)
    (pkg / "consts.py").write_text("G = 1.0\n")
    assert cache_key(pkg) != first


def test_the_remembered_key_is_read_back_and_every_edit_computes_it_again(tmp_path):
    pkg, root = _tree(tmp_path), tmp_path / "cache"
    assert _remembered_cache_key(root, pkg) == cache_key(pkg)
    (memo,) = (root / "uav_jsbsim-keys").iterdir()
    memo.write_text("0123456789abcdef")  # planted: read back, not computed again
    assert _remembered_cache_key(root, pkg) == "0123456789abcdef"
    (pkg / "consts.py").write_text("G = 9.81\n")  # another size
    assert _remembered_cache_key(root, pkg) == cache_key(pkg) != "0123456789abcdef"
    for memo in (root / "uav_jsbsim-keys").iterdir():
        memo.write_text("0123456789abcdef")
    (pkg / "consts.py").write_text("G = 9.80\n")  # the same size, a later time
    later_s = (pkg / "consts.py").stat().st_mtime + 5.0
    os.utime(pkg / "consts.py", (later_s, later_s))
    assert _remembered_cache_key(root, pkg) == cache_key(pkg) != "0123456789abcdef"
    not_a_folder = tmp_path / "a-file"
    not_a_folder.write_text("")  # nowhere to remember it: computed each time
    assert _remembered_cache_key(not_a_folder, pkg) == cache_key(pkg)


def _python(script: Path, code: str, **env: str) -> str:
    script.write_text(code)  # a file, not -c: numba caches only functions defined in files
    full = {k: v for k, v in os.environ.items() if k != "UAV_JSBSIM_JIT"} | env
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=full, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_switch_off_hands_back_the_very_function(tmp_path):
    code = (
        "from uav_jsbsim.kernels import kernel, COMPILED, CACHE_DIR\n"
        "def f(x):\n    return x + 1.0\n"
        "print(kernel(f) is f, COMPILED, CACHE_DIR)\n"
    )
    assert _python(tmp_path / "off.py", code, UAV_JSBSIM_JIT="off") == "True False None"
    compiled = _python(tmp_path / "on.py", code).split()
    assert compiled[:2] == ["False", "True"]
    assert Path(compiled[2]).name.startswith("uav_jsbsim-")


def test_a_bad_switch_value_is_refused_with_the_fix():
    out = subprocess.run(
        [sys.executable, "-c", "import uav_jsbsim.kernels"],
        capture_output=True,
        text=True,
        env=os.environ | {"UAV_JSBSIM_JIT": "fast"},
        timeout=120,
    )
    assert out.returncode != 0
    assert "UAV_JSBSIM_JIT='fast' is not one of auto, on, off" in out.stderr


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),  # half a turn is a right turn
        (3.0 * math.pi, math.pi),
        (-3.0 * math.pi, math.pi),
        (2.0 * math.pi + 0.5, 0.5),
        (-2.0 * math.pi - 0.5, -0.5),
        (math.radians(181.0), math.radians(-179.0)),
    ],
)
def test_wrap_pi_hand_cases(angle, wrapped):
    assert wrap_pi(angle) == pytest.approx(wrapped, abs=1e-12)


def test_wrap_pi_keeps_angles_inside_bit_for_bit_and_nan_for_non_finite():
    for a in (1e-300, -1.0, 3.0, math.pi - 1e-15):
        assert wrap_pi(a) == a
    assert math.isnan(wrap_pi(math.inf))
    assert math.isnan(wrap_pi(math.nan))


def test_clip_sign_and_norms():
    assert clip(5.0, -1.0, 2.0) == 2.0
    assert clip(-5.0, -1.0, 2.0) == -1.0
    assert clip(0.5, -1.0, 2.0) == 0.5
    assert math.isnan(clip(math.nan, -1.0, 2.0))
    assert (sign(-3.0), sign(0.0), sign(2.0), sign(math.nan)) == (-1.0, 0.0, 1.0, 0.0)
    assert norm2(3.0, 4.0) == 5.0
    assert norm3(2.0, 3.0, 6.0) == 7.0


def test_ieee_division_exp_and_sqrt_never_raise():
    from uav_jsbsim.kernels.scalar import div, exp, sqrt

    assert div(1.0, 4.0) == 0.25
    assert div(1.0, 0.0) == math.inf and div(-1.0, 0.0) == -math.inf and div(1.0, -0.0) == -math.inf
    assert math.isnan(div(0.0, 0.0)) and math.isnan(div(math.nan, 0.0))
    assert exp(0.0) == 1.0 and exp(1000.0) == math.inf and exp(-1000.0) == 0.0
    assert sqrt(9.0) == 3.0 and math.isnan(sqrt(-1.0)) and math.isnan(sqrt(math.nan))
