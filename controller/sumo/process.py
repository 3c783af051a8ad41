"""SUMO as a process of its own behind traci, which is ended if it does not exit after the last step.

sumo-gui 1.28 under Xvfb now and then never returns from its shutdown (its main thread
waits for the GUI thread, which sleeps in its event loop) or crashes there. Inside the
Python process (libsumo) that hang cannot be ended: libsumo holds the GIL. As a process
of its own it can: :meth:`SumoProcess.close` closes the connection and waits up to a
timeout for the process to exit, then kills it. The run's own results are written by
Python and are complete either way; by then SUMO has written its output files too.
"""

from __future__ import annotations

import subprocess
import threading
from dataclasses import dataclass
from typing import Any

from controller.errors import SimulationError

SHUTDOWN_TIMEOUT_S = 10.0  # a healthy sumo-gui exits within ~1 s of the close
START_ATTEMPTS = 3  # a free port may be taken by another program before SUMO binds it
# A healthy sumo-gui answers traci's first command within ~2 s of its start; now and then it
# accepts the connection and never answers (traci would wait for ever): then it is ended and
# started again.
START_TIMEOUT_S = 15.0


@dataclass(frozen=True)
class Shutdown:
    """How SUMO's process ended after the connection was closed."""

    ended: bool  # it did not exit within the timeout and was killed
    exit_code: int

    def note(self, name: str, timeout_s: float) -> str | None:
        if self.ended:
            return f"{name} did not exit within {timeout_s:g} s after the last step and was ended"
        if self.exit_code != 0:
            return f"{name} exited with code {self.exit_code} after the last step"
        return None


@dataclass
class SumoProcess:
    proc: subprocess.Popen[bytes]

    @classmethod
    def start(cls, traci: Any, cmd: list[str], *, timeout_s: float = START_TIMEOUT_S) -> SumoProcess:
        """Start ``cmd`` listening on a free port and connect ``traci`` (the module) to it; an
        attempt that has not connected and answered within ``timeout_s`` is ended and made again."""
        from sumolib.miscutils import getFreeSocketPort

        for attempt in range(START_ATTEMPTS):
            port = getFreeSocketPort()
            proc = subprocess.Popen([*cmd, "--remote-port", str(port)])
            watchdog = threading.Timer(timeout_s, proc.kill)  # unblocks traci's wait for an answer
            watchdog.start()
            # A label per attempt: a connection that failed on its first command stays in traci's
            # pool under its label (its close fails on the dead socket) and would block that label.
            label = f"sumo-{port}-{attempt}"
            try:
                traci.init(port, proc=proc, label=label)  # with the process traci stops retrying once it has exited
                return cls(proc)
            except Exception:  # SUMO exited (port taken, bad input, the watchdog) before it answered
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
                _forget_connection(traci, label)
            finally:
                watchdog.cancel()
        raise SimulationError(f"SUMO did not accept a connection ({START_ATTEMPTS} attempts)")

    def close(self, traci: Any, *, timeout_s: float = SHUTDOWN_TIMEOUT_S) -> Shutdown:
        """Close the connection and see the process end (killed after ``timeout_s``)."""
        ended = threading.Event()

        def end() -> None:  # also unblocks a close still waiting for SUMO's reply
            if self.proc.poll() is None:
                ended.set()
                self.proc.kill()

        watchdog = threading.Timer(timeout_s, end)
        watchdog.start()
        try:
            traci.close(wait=False)
        except Exception:  # SUMO already gone (it crashed, or the watchdog ended it)
            pass
        finally:
            code = self.proc.wait()
            watchdog.cancel()
        return Shutdown(ended=ended.is_set(), exit_code=code)


def _forget_connection(traci: Any, label: str) -> None:
    """Close what traci registered under ``label`` before its first command failed, if it can."""
    if traci.connection.has(label):
        try:
            traci.connection.get(label).close(wait=False)
        except Exception:  # the socket is already gone: the entry stays, under a label never used again
            pass
