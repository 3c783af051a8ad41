"""``rampctl``: the command line. Bad input exits 2 with one line, SUMO failures exit 1."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from controller.config import add_set_option, load_scenario
from controller.errors import InputError, SimulationError, Terminated
from controller.files import jsonable
from controller.methods.registry import method_names
from controller.outputs import RUN, claim
from controller.subcommand import add_command


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse prints usage too)
        raise InputError(message)


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper.toml")
    add_set_option(p, help="override a scenario key (dotted path, TOML value); repeatable")


def _cmd_run(a: argparse.Namespace) -> int:
    from controller.run.loop import run_to_dir
    from controller.run.spec import RunSpec

    backend = a.backend or "libsumo"
    if a.gui:
        from controller.sumo.display import require_display
        from controller.sumo.sim import gui_backend

        backend = gui_backend(a.backend)
        require_display()  # before anything is written: bad input leaves nothing
    sc = load_scenario(a.scenario, a.overrides)
    seed = sc.run.seed if a.seed is None else a.seed
    spec = RunSpec(distance_m=a.distance, seed=seed, method=a.method, backend=backend)
    out = Path(a.out) if a.out else Path("runs") / f"{sc.name}_{a.method}_d{a.distance:g}_s{seed}"
    if claim(out, RUN, force=a.force):  # a failure then goes beside it: that must be free too
        claim(out.with_name(out.name + ".failed"), RUN, force=True)
    summary = run_to_dir(sc, spec, out, gui=a.gui, delay_ms=a.delay)
    keys: tuple[str, ...] = (
        "method",
        "seed",
        "distance_m",
        "merged",
        "collisions",
        "decision_time_s",
        "lane_change_start_s",
        "lane_change_end_s",
        "mean_speed_mps",
        "min_ttc_fv_s",
    )
    if sc.experiment == "traffic":
        keys = (*keys[:5], *TRAFFIC_KEYS)
    print(json.dumps(jsonable({k: summary.get(k) for k in keys})))
    print(f"run directory: {out}")
    return 0


TRAFFIC_KEYS = (
    "av_count",
    "av_merged",
    "av_caused_collisions",
    "inflow_veh_per_h",
    "throughput_veh_per_h",
    "main_delay_s_per_veh",
    "ramp_delay_s_per_veh",
    "co2_g_per_km",
)


def _cmd_net(a: argparse.Namespace) -> int:
    from controller.sumo.netgen import build_net, shipped_net_dirs

    for net_dir in [Path(a.net_dir)] if a.net_dir is not None else shipped_net_dirs():
        print(build_net(net_dir))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from controller import __version__

    p = _Parser(prog="rampctl", description=__doc__)
    p.add_argument("--version", action="version", version=f"rampctl {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = add_command(sub, "run", _cmd_run, help="run one scenario in SUMO and write a run directory")
    _scenario_args(r)
    r.add_argument("--distance", type=float, default=0.0, help="initial x_FV - x_AV in m (positive: FV ahead)")
    r.add_argument("--seed", type=int, default=None, help="SUMO seed (default: run.seed)")
    r.add_argument("--method", choices=method_names(), default="proposed")
    r.add_argument(
        "--backend", choices=("libsumo", "traci"), default=None, help="default libsumo; with --gui always traci"
    )
    r.add_argument("--out", default=None, help="run directory (default: runs/<scenario>_<method>_d<D>_s<SEED>)")
    r.add_argument("--force", action="store_true", help="replace an earlier run directory at --out (nothing else)")
    r.add_argument("--gui", action="store_true", help="live view in sumo-gui")
    r.add_argument("--delay", type=float, default=0.0, help="sumo-gui delay per step in ms")

    n = add_command(
        sub,
        "net",
        _cmd_net,
        help="rebuild the shipped nets (sumo_net/, sumo_net/traffic/, sumo_net/nets/*/) with netconvert",
    )
    n.add_argument("--net-dir", default=None, help="only the net of this directory (its one *.netccfg)")

    for register in _extensions():
        register(sub, _scenario_args)
    return p


def _extensions() -> list[Callable[..., Any]]:
    """Subcommands that live in their own modules (sweep, trajectories, figures, replay)."""
    from analysis.cli import register_cli as figures
    from controller.baselines.compare import register_cli as trajectories
    from controller.gui.replay import register_cli as replay
    from controller.sweep.runner import register_cli as sweep

    return [sweep, trajectories, replay, figures]


def _one_line(text: str) -> str:
    """Messages quote user input, which may hold newlines or other control characters."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _os_error(exc: OSError) -> str:
    """The file system's complaint, as one line naming the file."""
    if exc.filename is not None:
        return f"cannot write {exc.filename}: {exc.strerror or exc}"
    return str(exc)


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    # SIGTERM (kill, a scheduler, a CI timeout) stops as cleanly as Ctrl-C; restored at the end,
    # as main also runs inside other programs (the tests)
    in_main_thread = threading.current_thread() is threading.main_thread()  # only it may set handlers
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main_thread else None
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"rampctl: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"rampctl: SUMO failed: {_one_line(str(exc))}", file=sys.stderr)
        return 1
    except OSError as exc:  # disk full, a file removed underneath: nothing half-written was published
        print(f"rampctl: error: {_one_line(_os_error(exc))}", file=sys.stderr)
        return 1
    except Terminated:
        print("rampctl: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("rampctl: interrupted", file=sys.stderr)
        return 130
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
