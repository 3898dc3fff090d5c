"""Shared fixtures of the Python package's tests.

The tests need the plant FMUs and the qimpc-cosim binary that `cargo test
--workspace` builds; `cargo xtask test` runs them after it and says where
they are (QIMPC_FMUS, QIMPC_COSIM). Without them a test fails with a
message naming the variable, never skips.
"""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


@pytest.fixture(scope="session")
def fmus() -> Path:
    """The folder with the five plant FMUs and their configs."""
    # Where the integration tests package them (always under the
    # workspace's own target/, as tests/src/fmus_task.rs does).
    d = Path(os.environ.get("QIMPC_FMUS", ROOT / "target" / "fmus" / "models"))
    if not (d / "room.fmu").is_file():
        pytest.fail(
            f"no plant FMUs in {d}: run `cargo xtask test` (or `cargo test -p qimpc-integration "
            "--test e2e_run_cli` first), or set QIMPC_FMUS to the folder with room.fmu"
        )
    return d


@pytest.fixture(scope="session")
def cosim() -> Path:
    """The qimpc-cosim binary."""
    exe = Path(os.environ.get("QIMPC_COSIM", _target_dir() / "debug" / "qimpc-cosim"))
    if not exe.is_file():
        pytest.fail(f"no qimpc-cosim at {exe}: `cargo build -p qimpc`, or set QIMPC_COSIM")
    return exe


@pytest.fixture(scope="session")
def golden() -> Path:
    return ROOT / "tests" / "data" / "golden"


def run_cli(cosim: Path, *args, cwd=None) -> subprocess.CompletedProcess:
    """Runs qimpc-cosim with `args`; returns the completed process."""
    return subprocess.run(
        [str(cosim), *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600
    )


@pytest.fixture(scope="session")
def controller_library() -> Path:
    """The controller FMU's shared library (libqimpc_controller.so)."""
    lib = os.environ.get("QIMPC_CONTROLLER_LIBRARY")
    if not lib or not Path(lib).is_file():
        pytest.fail(
            "QIMPC_CONTROLLER_LIBRARY does not name the controller library: run `cargo xtask "
            "test`, or `cargo build --release -p qimpc_controller` and set it to "
            "target/release/libqimpc_controller.so"
        )
    return Path(lib)
