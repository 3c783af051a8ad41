"""Build the shipped nets from their plain XML with netconvert (``rampctl net``).

Each net directory holds one netconvert configuration, ``<name>.netccfg``, naming its plain
XML sources (nodes, edges, connections, or an OSM extract) and any options, and the net
built from it, ``<name>.net.xml``. The paper's road (``sumo_net/ramp.netccfg``) and the
traffic experiment's (``sumo_net/traffic/``) turn junction-internal links and offset
normalisation off (docs/sumo-notes.md); the nets under
``sumo_net/nets/`` use netconvert's defaults, as a user's own net would (docs/nets.md).
netconvert stamps the file with the time of generation; that header comment is stripped
so that regenerating gives a byte-identical file.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from controller.errors import InputError, SimulationError
from controller.sumo.tools import sumo_binary

SUMO_NET = Path(__file__).resolve().parents[2] / "sumo_net"
_HEADER = re.compile(r"<!-- generated on .*?-->\s*", re.DOTALL)


def shipped_net_dirs() -> list[Path]:
    """The paper's net directory, the traffic experiment's and each one under ``sumo_net/nets/``."""
    return [SUMO_NET, SUMO_NET / "traffic", *sorted(p for p in (SUMO_NET / "nets").iterdir() if p.is_dir())]


def net_config(net_dir: Path) -> Path:
    """The one ``*.netccfg`` of a net directory."""
    found = sorted(Path(net_dir).glob("*.netccfg"))
    if len(found) != 1:
        raise InputError(f"--net-dir: {net_dir}: needs exactly one *.netccfg, found {len(found)}")
    return found[0]


def build_net(net_dir: Path, *, output: Path | None = None) -> Path:
    """Run netconvert on ``net_dir``'s configuration; return the net file's path
    (default: ``<name>.net.xml`` beside the configuration)."""
    cfg = net_config(net_dir)
    out = Path(output) if output is not None else cfg.with_name(cfg.name.removesuffix(".netccfg") + ".net.xml")
    tmp = out.with_name(out.name + ".tmp")
    cmd = [sumo_binary("netconvert"), "--configuration-file", cfg.name, "--output-file", str(tmp.resolve())]
    proc = subprocess.run(cmd, cwd=cfg.parent, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise SimulationError(f"netconvert failed on {cfg}: {proc.stderr.strip() or proc.stdout.strip()}")
    text = _HEADER.sub("", tmp.read_text(encoding="utf-8"), count=1)
    tmp.unlink()
    out.write_text(text, encoding="utf-8")
    return out
