"""SUMO behind traci as a process of its own: a start that never answers is ended and made
again, and the failed attempts leave traci free for the next start."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
import traci
from sumolib import checkBinary

from controller.errors import SimulationError
from controller.sumo.process import START_ATTEMPTS, SumoProcess

# Accepts traci's connection on --remote-port and never answers: sumo-gui's occasional hang at its start.
SILENT_SERVER = """
import socket, sys, time
port = int(sys.argv[sys.argv.index("--remote-port") + 1])
s = socket.socket()
s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("localhost", port))
s.listen(1)
conn, _ = s.accept()
time.sleep(600)
"""


def test_a_start_that_never_answers_is_ended_and_traci_left_free(tmp_path: Path, root: Path) -> None:
    script = tmp_path / "silent.py"
    script.write_text(SILENT_SERVER)
    began = time.monotonic()
    with pytest.raises(SimulationError, match=f"{START_ATTEMPTS} attempts"):
        SumoProcess.start(traci, [sys.executable, str(script)], timeout_s=1.0)
    assert time.monotonic() - began < 120.0  # it returns at all: traci alone would wait for ever
    sumo = SumoProcess.start(traci, [checkBinary("sumo"), "-n", str(root / "sumo_net" / "ramp.net.xml")])
    try:
        assert traci.simulation.getTime() == 0.0
    finally:
        assert sumo.close(traci).exit_code == 0
