"""``rampctl``: the command line. Bad input exits 2 with one line, SUMO failures exit 1."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from controller.config import add_set_option, load_scenario
from controller.errors import InputError, SimulationError
from controller.files import jsonable
from controller.methods.registry import method_names


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse prints usage too)
        raise InputError(message)


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario TOML file, e.g. scenarios/paper.toml")
    add_set_option(p, help="override a scenario key (dotted path, TOML value); repeatable")


def _cmd_run(a: argparse.Namespace) -> int:
    from controller.run.loop import run_to_dir
    from controller.run.spec import RunSpec

    if a.gui:
        from controller.sumo.display import require_display

        require_display()  # before anything is written: bad input leaves nothing
    sc = load_scenario(a.scenario, a.overrides)
    seed = sc.run.seed if a.seed is None else a.seed
    spec = RunSpec(distance_m=a.distance, seed=seed, method=a.method, backend=a.backend)
    out = Path(a.out) if a.out else Path("runs") / f"{sc.name}_{a.method}_d{a.distance:g}_s{seed}"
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
    from controller.sumo.netgen import build_net

    print(build_net(Path(a.net_dir)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from controller import __version__

    p = _Parser(prog="rampctl", description=__doc__)
    p.add_argument("--version", action="version", version=f"rampctl {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run one scenario in SUMO and write a run directory")
    _scenario_args(r)
    r.add_argument("--distance", type=float, default=0.0, help="initial x_FV - x_AV in m (positive: FV ahead)")
    r.add_argument("--seed", type=int, default=None, help="SUMO seed (default: run.seed)")
    r.add_argument("--method", choices=method_names(), default="proposed")
    r.add_argument("--backend", choices=("libsumo", "traci"), default="libsumo")
    r.add_argument("--out", default=None, help="run directory (default: runs/<scenario>_<method>_d<D>_s<SEED>)")
    r.add_argument("--gui", action="store_true", help="live view in sumo-gui")
    r.add_argument("--delay", type=float, default=0.0, help="sumo-gui delay per step in ms")
    r.set_defaults(func=_cmd_run)

    n = sub.add_parser("net", help="regenerate sumo_net/ramp.net.xml with netconvert")
    n.add_argument("--net-dir", default=str(Path(__file__).resolve().parents[1] / "sumo_net"))
    n.set_defaults(func=_cmd_net)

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


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"rampctl: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"rampctl: SUMO failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rampctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
