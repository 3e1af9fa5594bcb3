"""`write_sim_bag`: a SimLog as a whole bag, written atomically (bag/writer.py) with either encoder."""

from __future__ import annotations

import os

from evarobot_lowlevel.bag.writer import write_series
from evarobot_lowlevel.sim.log import SimLog


def write_sim_bag(path: str | os.PathLike[str], log: SimLog, storage: str = 'mcap', *, fast: bool = True) -> None:
    """Write every contract topic of an offline run to a rosbag2 (v9) bag at `path`, atomically."""
    if fast:
        from evarobot_lowlevel.sim.output import fast as encoder
    else:
        from evarobot_lowlevel.sim.output import plain as encoder  # type: ignore[no-redef]
    write_series(path, encoder.encode(log), storage)
