"""The workspace as a user meets it: set-up runs again in seconds and changes nothing, and a colcon
build gives `ros2 run`-compatible executables (the ament index lookup that `ros2 run` does)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from c4il_msgs.srv import Reset

from ros_procs import ros_client, start_node

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
PYTHON_PACKAGES = ["c4il_sim", "c4il_matcher", "c4il_learner"]

pytestmark = pytest.mark.slow


def declared_executables() -> dict[str, list[str]]:
    """The console scripts each ament_python package declares in its setup.py."""
    found = {}
    for package in PYTHON_PACKAGES:
        text = (ROOT / "src" / package / "setup.py").read_text()
        found[package] = re.findall(r'"([a-z_0-9]+) = [a-z_0-9.]+:main"', text)
        assert found[package], f"{package}/setup.py declares no console script"
    return found


def sourced_env(prefix: Path) -> dict[str, str]:
    """The environment after `. prefix/setup.sh`, as a user's shell would have it."""
    out = subprocess.run(
        ["sh", "-c", f'. "{prefix}/setup.sh" && env -0'], capture_output=True, check=True, timeout=60
    )
    return dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)


def test_colcon_build_installs_every_executable_where_ros2_run_finds_it(tmp_path: Path) -> None:
    env = dict(os.environ)
    env["PATH"] = f"{VENV / 'bin'}:{env['PATH']}"
    env["AMENT_PREFIX_PATH"] = env["CMAKE_PREFIX_PATH"] = str(VENV)
    build = subprocess.run(
        [str(VENV / "bin" / "colcon"), "--log-base", str(tmp_path / "log"), "build",
         "--base-paths", str(ROOT / "src"), "--build-base", str(tmp_path / "build"),
         "--install-base", str(tmp_path / "install"), "--merge-install",
         "--cmake-args", f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}", "-DBUILD_TESTING=OFF"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert build.returncode == 0, f"colcon build failed:\n{build.stdout[-3000:]}\n{build.stderr[-3000:]}"

    prefix = tmp_path / "install"
    user_env = sourced_env(prefix)
    lookup = (
        "import sys, os\n"
        "from ament_index_python.packages import get_package_prefix\n"
        "for pkg_exe in sys.argv[1:]:\n"
        "    pkg, exe = pkg_exe.split('/')\n"
        "    print(os.path.join(get_package_prefix(pkg), 'lib', pkg, exe))\n"
    )
    wanted = [f"{pkg}/{exe}" for pkg, exes in declared_executables().items() for exe in exes]
    out = subprocess.run(
        [str(VENV / "bin" / "python"), "-c", lookup, *wanted],
        env=user_env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    paths = [Path(line) for line in out.stdout.split()]
    assert len(paths) == len(wanted)
    for name, path in zip(wanted, paths, strict=True):
        assert path.parent.parent.parent == prefix, f"{name} resolved outside the colcon prefix: {path}"
        assert path.is_file() and os.access(path, os.X_OK), f"{name}: {path} is not an executable file"

    # Start one resolved executable, running the colcon-installed code, and see it answer over DDS.
    sim_node = next(p for p in paths if p.name == "sim_node")
    with (
        start_node(
            str(sim_node), ns="/colcon", params={"env_id": "InvertedPendulum-v5"}, env=user_env
        ) as proc,
        ros_client("colcon_probe") as client,
    ):
        reset = client.node.create_client(Reset, "/colcon/reset")
        response = client.call(reset, Reset.Request(seed=3), proc=proc)
        assert response.success and len(response.observation) == 4
    code = "import c4il_sim, c4il_msgs; print(c4il_sim.__file__, c4il_msgs.__file__)"
    where = subprocess.run(
        [str(VENV / "bin" / "python"), "-c", code], env=user_env, capture_output=True, text=True, timeout=60
    )
    assert all(str(prefix) in p for p in where.stdout.split()), where.stdout


def _written_by_setup() -> dict[str, tuple[int, int, str]]:
    """What scripts/setup.sh writes into the venv, each path's mtime, size and link target."""
    paths = [*VENV.glob(".c4il-*"), *(VENV / "share" / "ament_index").rglob("*")]
    for package in PYTHON_PACKAGES:
        paths += [*(VENV / "share" / package).rglob("*"), *(VENV / "lib" / package).rglob("*")]
    found = {}
    for p in paths:
        stat = p.lstat()
        target = os.readlink(p) if p.is_symlink() else ""
        found[str(p.relative_to(VENV))] = (stat.st_mtime_ns, stat.st_size, target)
    return found


def test_setup_run_again_installs_and_writes_nothing() -> None:
    """`make demo` and `make test` set up first, every time: on a set-up venv that must take seconds
    and touch nothing (a node started by `ros2 run` meanwhile reads the ament index it writes).

    The cold path, a set-up from a fresh clone, is what `make test` itself runs first on a clean
    clone (`.ci/run`); `make bench-setup` times it."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "_ROS_WHEELS", "PYTHON"))}
    env["PATH"] = ":".join(p for p in env["PATH"].split(":") if not p.startswith(str(VENV)))
    env.pop("LD_LIBRARY_PATH", None)
    before = _written_by_setup()
    assert any(k.startswith("lib/c4il_sim/") for k in before), sorted(before)
    started = time.monotonic()
    again = subprocess.run(
        ["bash", "scripts/setup.sh"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    took = time.monotonic() - started
    assert again.returncode == 0, again.stderr
    assert again.stdout == "", f"a set-up venv was set up again (run `make setup` first):\n{again.stdout}"
    assert _written_by_setup() == before
    print(f"set-up of a set-up venv: {took:.1f} s")
