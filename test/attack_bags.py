"""Bags built to attack the bag commands: rewritten copies of a small synthetic bag (shared by the attack tests)."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.mcap_read import scan
from evarobot_lowlevel.bag.mcap_write import McapWriter
from evarobot_lowlevel.bag.recover import recover_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.sim.log import SimLog

Rewrite = Callable[[str, int, bytes], tuple[int, bytes] | None]  # (topic, log time, data) -> new, or None: drop


def sim_bag(path: Path, change: Callable[[SimLog], None] | None = None, duration_s: float = 3.0) -> Path:
    """A synthetic run written as a bag, after `change` edited its log (NaN, huge values, ...)."""
    log = synthetic_log(duration_s)
    if change is not None:
        change(log)
    write_sim_bag(path, log)
    return path


def rewritten(good: Path, path: Path, message: Rewrite | None = None, types: dict[str, str] | None = None) -> Path:
    """A copy of bag `good` whose messages went through `message` and whose topics in `types` declare
    another message type; metadata.yaml is rebuilt from the new file."""
    mcap = next(good.glob('*.mcap'))
    found = scan(mcap)
    path.mkdir()
    writer = McapWriter(path / f'{path.name}_0.mcap')
    schemas: dict[tuple[str, int], int] = {}
    channels: dict[int, int] = {}
    topic_of = {}
    for cid, chan in found.channels.items():
        schema = found.schemas[chan.schema_id]
        name = (types or {}).get(chan.topic, schema.name)
        key = (name, schema.id)
        if key not in schemas:
            schemas[key] = writer.add_schema(name, schema.data.decode(), schema.encoding)
        meta = dict(chan.metadata)
        if chan.topic in (types or {}):
            meta.pop('topic_type_hash', None)  # as a writer that declares the type and nothing else
        channels[cid] = writer.add_channel(chan.topic, schemas[key], meta, chan.message_encoding)
        topic_of[cid] = chan.topic
    for cid, t_ns, data in found.messages:
        out = (t_ns, bytes(data)) if message is None else message(topic_of[cid], t_ns, bytes(data))
        if out is not None:
            writer.write(channels[cid], out[0], out[1])
    writer.close()
    shutil.copy(good / 'metadata.yaml', path / 'metadata.yaml')
    recover_bag(path)  # a sound file: only metadata.yaml is rewritten from it
    return path


def float_arrays(topic: str, change: Callable[[np.ndarray], np.ndarray]) -> Rewrite:
    """A Rewrite that changes the data of every Float64MultiArray on `topic`."""
    ts = contract.typestore()

    def rewrite(name: str, t_ns: int, data: bytes) -> tuple[int, bytes]:
        if name != topic:
            return t_ns, data
        msg = ts.deserialize_cdr(data, 'std_msgs/msg/Float64MultiArray')
        msg.data = np.asarray(change(np.asarray(msg.data, np.float64)), np.float64)
        return t_ns, bytes(ts.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))

    return rewrite


def flip_tail(good: Path, path: Path, count: int, tail_bytes: int, seed: int) -> Path:
    """A copy of `good` with `count` bits flipped in the last `tail_bytes` of its MCAP (the summary)."""
    rng = np.random.default_rng(seed)
    shutil.copytree(good, path)
    mcap = next(path.glob('*.mcap'))
    buf = bytearray(mcap.read_bytes())
    for pos in rng.integers(len(buf) - tail_bytes, len(buf), count):
        buf[pos] ^= 1 << int(rng.integers(8))
    mcap.write_bytes(bytes(buf))
    return path


# One interpreter runs every case (a subprocess each would take minutes on 2 cores): the real CLI `main` with
# stdout/stderr captured, a per-case alarm for hangs, and any exception that escapes recorded as a traceback.
DRIVER = r'''
import contextlib, io, json, signal, sys, time, traceback
from evarobot_lowlevel.cli import build_parser, main
build_parser()  # import every subcommand once, before any case is timed

class Hang(BaseException):
    pass

def on_alarm(signum, frame):
    raise Hang()

signal.signal(signal.SIGALRM, on_alarm)
limit = float(sys.argv[1])
for line in sys.stdin:
    name, argv = json.loads(line)
    so, se = io.StringIO(), io.StringIO()
    start = time.monotonic()
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
            code = main(argv)
    except SystemExit as e:
        code = e.code
    except Hang:
        code = 'hang'
    except BaseException:
        code = 'traceback'
        se.write(traceback.format_exc())
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    print(json.dumps({'name': name, 'argv': argv, 'code': code, 'stdout': so.getvalue()[-20000:],
                      'stderr': se.getvalue()[-20000:], 'elapsed_s': time.monotonic() - start}), flush=True)
'''


def run_cases(cases: dict[str, list[str]], cwd: Path, env: dict[str, str], limit_s: float = 30.0,
              timeout_s: float = 600.0) -> dict[str, dict]:
    """Run every case (name → argv) through the CLI in one interpreter; name → result."""
    import json
    import subprocess
    import sys

    lines = '\n'.join(json.dumps([name, argv]) for name, argv in cases.items())
    proc = subprocess.run([sys.executable, '-c', DRIVER, str(limit_s)], input=lines, cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout_s)
    results = {}
    for line in proc.stdout.splitlines():
        if line.startswith('{"name"'):
            res = json.loads(line)
            results[res['name']] = res
    assert results or proc.returncode == 0, proc.stderr[-3000:]
    return results


def digest(paths: list[Path]) -> dict[str, str]:
    """sha256 of every file under `paths` (relative name → hex); what 'no data lost' compares."""
    import hashlib

    out = {}
    for root in paths:
        files = [root] if root.is_file() else sorted(p for p in root.rglob('*') if p.is_file()) if root.exists() else []
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def one_line_error(res: dict) -> bool:
    """Exit 2 with exactly one line on stderr and no traceback."""
    lines = res['stderr'].strip().splitlines()
    return res['code'] == 2 and len(lines) == 1 and 'Traceback' not in res['stderr']
