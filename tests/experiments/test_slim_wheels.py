"""experiments.bench.slim_wheels: the dropped folders leave the wheel and its RECORD, pip still installs the rest."""

from __future__ import annotations

import base64
import hashlib
import subprocess
import sys
import zipfile

from experiments.bench import slim_wheels

FILES = {
    "mujoco/__init__.py": b"VALUE = 1\n",
    "mujoco/mjx/test_data/model.xml": b"<mujoco/>\n" * 100,
    "mujoco/experimental/studio/app.bin": b"\0" * 1000,
    "mujoco/experimental/implot/imgui.bin": b"\1" * 100,
    "mujoco/rendering/filament/__init__.py": b"FILAMENT = True\n",
    "mujoco/include/mujoco/mujoco.h": b"/* header */\n" * 50,
    "mujoco/_render_filament.so": b"\2" * 200,
    "mujoco/_render.so": b"\3" * 10,  # kept: the prefix "mujoco/_render_filament" must not take it
    "mujoco/rendering/classic/renderer.py": b"KEPT = True\n",
}
KEPT = "mujoco/rendering/classic/renderer.py"
DIST = "mujoco-0.0.1.dist-info"


def _record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}\n"


def _wheel(path):
    meta = {
        f"{DIST}/METADATA": b"Metadata-Version: 2.1\nName: mujoco\nVersion: 0.0.1\n",
        f"{DIST}/WHEEL": b"Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
    }
    files = {**FILES, **meta}
    record = "".join(_record_line(n, d) for n, d in files.items()) + f"{DIST}/RECORD,,\n"
    with zipfile.ZipFile(path, "w") as z:
        for name, data in files.items():
            z.writestr(name, data)
        z.writestr(f"{DIST}/RECORD", record)
    return path


def test_slimmed_wheel_lacks_the_dropped_folders_and_still_installs(tmp_path):
    wheel = _wheel(tmp_path / "mujoco-0.0.1-py3-none-any.whl")
    before, after = slim_wheels.slim(wheel)
    assert after < before
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        record = z.read(f"{DIST}/RECORD").decode()
    kept = {"mujoco/__init__.py", "mujoco/_render.so", KEPT}
    assert names == kept | {f"{DIST}/METADATA", f"{DIST}/WHEEL", f"{DIST}/RECORD"}
    assert not any(word in record for word in ("test_data", "experimental", "filament", "include/")), record
    assert all(name in record for name in kept)
    assert slim_wheels.slim(wheel) == (after, after)  # nothing left to drop: the file is not rewritten

    target = tmp_path / "site"
    install = [sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps", "--target", str(target)]
    subprocess.run([*install, str(wheel)], check=True, capture_output=True)
    assert (target / KEPT).read_bytes() == FILES[KEPT]
    assert not (target / "mujoco/mjx/test_data").exists() and not (target / "mujoco/experimental").exists()


def test_a_folder_that_is_not_there_is_refused_in_one_line(tmp_path, capsys):
    assert slim_wheels.main([f"folder={tmp_path / 'nope'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a folder" in err[0]
