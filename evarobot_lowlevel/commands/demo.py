"""`evarobot demo`: the paper's two cases (0 kg and 10 kg), bags, figures and metrics in one folder."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from evarobot_lowlevel.errors import EvarobotError

MARKER = '.evarobot-demo'
CASES = (('payload_0kg_robust', 0.0, 'robust'), ('payload_10kg_robust', 10.0, 'robust'),
         ('payload_10kg_paper', 10.0, 'paper'))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot demo`."""
    parser.add_argument('--out', default='out/demo', metavar='DIR', help='output folder (replaced if a demo)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='bag storage')
    parser.add_argument('--seed', type=int, default=0, metavar='N', help='disturbance seed')


def _fresh(out: Path) -> None:
    """Empty `out` if an earlier demo made it; refuse to touch anything else."""
    if out.exists():
        if not (out / MARKER).exists():
            raise EvarobotError(f'{out} exists and is not a demo folder: choose another --out')
        shutil.rmtree(out)
    (out / 'bags').mkdir(parents=True)
    (out / MARKER).write_text('made by evarobot demo; replaced on the next run\n')


def run(args: argparse.Namespace) -> int:
    """Simulate the cases offline, write their bags, analyze them together."""
    from evarobot_lowlevel.bag.analysis import analyze_bags
    from evarobot_lowlevel.bag.writer import write_sim_bag
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.sim.summary import format_summary, summarise

    out = Path(args.out)
    _fresh(out)
    summaries = {}
    bags = []
    for name, payload, mode in CASES:
        scenario = Scenario().with_overrides({'payload.mass_kg': payload, 'estimator.mode': mode,
                                              'disturbance.seed': args.seed})
        log = simulate(scenario)
        summary = summarise(log, scenario.motor.supply_voltage_v)
        summaries[name] = summary
        bag = out / 'bags' / name
        write_sim_bag(bag, log, storage=args.storage)
        bags.append(bag)
        print(f'== {name} (default disturbance {scenario.disturbance.std_nm} N m, seed {args.seed})')
        print(format_summary(summary))
    (out / 'summary.json').write_text(json.dumps(summaries, indent=2) + '\n')
    analyze_bags(bags, out / 'analysis', progress=False)
    print(f'bags in {out / "bags"}, figures and metrics.json in {out / "analysis"}, summaries in '
          f'{out / "summary.json"}')
    return 0
