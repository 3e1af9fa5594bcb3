"""A study's chunks: the seeds of one case and payload, run as one batch; each named by a hash of its definition.

The robots of one batch share the timing, controller, estimator and reference (sim/batch.py), so a chunk
never mixes cases or payloads. A run's result depends only on its parameters and seed, never on the chunk
it ran in: `simulate_batch` runs each robot on its own.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import threading
from typing import Any

import numpy as np

from evarobot_lowlevel.study.spec import Study

FORMAT = 1  # bump when the part files' content changes meaning
_KERNEL_LOCK = threading.Lock()  # numba's workqueue threading layer is not safe from two threads at once


@dataclasses.dataclass(frozen=True)
class Chunk:
    """One task: the seeds of one case and payload. `first_run` is the run number of seeds[0]."""

    case_index: int
    payload_index: int
    seed_start: int  # index into the study's seeds
    definition: dict[str, Any]  # everything the results depend on (JSON-ready)
    key: str  # hash of the definition: the part file's name

    @property
    def seeds(self) -> list[int]:
        """The seeds of the runs."""
        return list(self.definition['seeds'])


def source_version() -> str:
    """Hash of the simulation sources (the numba cache key): a changed kernel recomputes every chunk."""
    from evarobot_lowlevel._jit import _source_hash

    return _source_hash()


def chunk_key(definition: dict[str, Any]) -> str:
    """Hash of a chunk's canonical JSON."""
    text = json.dumps(definition, sort_keys=True, separators=(',', ':'), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def make_chunks(study: Study, chunk_size: int | None = None) -> list[Chunk]:
    """Every chunk of the study, in run order (case, payload, then seed)."""
    size = chunk_size or study.chunk_size
    version = source_version()
    metrics = [{'kind': m.kind, 'params': dict(m.params)} for m in study.metrics]
    chunks = []
    for ci, case in enumerate(study.cases):
        for pi, payload in enumerate(study.payloads_kg):
            scenario = study.scenario(case, payload, 0).to_flat()  # resolved: 100 and 100.0 hash the same
            del scenario['disturbance.seed']
            for start in range(0, len(study.seeds), size):
                definition = {'format': FORMAT, 'source': version, 'scenario': scenario,
                              'seeds': study.seeds[start:start + size], 'log_rate_hz': study.log_rate_hz,
                              'metrics': metrics}
                chunks.append(Chunk(ci, pi, start, definition, chunk_key(definition)))
    return chunks


def _threads_here() -> int:
    """Threads of the Dask worker running this (1 outside a worker)."""
    try:
        from distributed import get_worker

        return max(1, int(get_worker().state.nthreads))
    except (ImportError, ValueError, AttributeError):
        return 1


def run_chunk(definition: dict[str, Any], threads: int | None = None) -> np.ndarray:
    """Simulate one chunk; one row per seed: the seed, then each metric (float64).

    Chunks in one process run one at a time, each on `threads` numba threads (default: the worker's).
    """
    from evarobot_lowlevel import _jit
    from evarobot_lowlevel.sim.batch import simulate_batch
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.study.metrics import Metric, RunView

    base = Scenario.from_flat({**definition['scenario'], 'disturbance.seed': 0})
    scenarios = [base.with_overrides({'disturbance.seed': s}) for s in definition['seeds']]
    metrics = [Metric('', m['kind'], tuple(sorted(m['params'].items())), ()) for m in definition['metrics']]
    with _KERNEL_LOCK:
        if _jit.ENABLED:
            import numba

            numba.set_num_threads(max(1, min(threads or _threads_here(), numba.config.NUMBA_NUM_THREADS)))
        batch = simulate_batch(scenarios, log_rate_hz=definition['log_rate_hz'])
    rows = np.zeros((len(scenarios), 1 + len(metrics)))
    for i, seed in enumerate(definition['seeds']):
        view = RunView(batch.estimates[i], batch.true_inertia[i], float(batch.tracking_rms_m[i]),
                       float(batch.tracking_max_m[i]), float(batch.saturated_share[i]))
        rows[i, 0] = seed
        rows[i, 1:] = [m.compute(view) for m in metrics]
    return rows


def warm_kernels() -> None:
    """Compile (or load from the numba cache) the batch kernel in this process, so workers here find it cached."""
    from evarobot_lowlevel.sim.batch import simulate_batch
    from evarobot_lowlevel.sim.params import Scenario

    simulate_batch([Scenario().with_overrides({'sim.duration_s': 0.01})])
