"""A `dask scheduler` and `dask worker` processes on localhost, started and stopped by a test."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

from conftest import PYTHON


class Cluster:
    """A `dask scheduler` and `dask worker` processes on localhost, as a user starts them."""

    def __init__(self, folder: Path, env: dict[str, str]) -> None:
        self.file = folder / 'scheduler.json'
        self.env = env
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.log = folder

    def start(self, workers: int) -> str:
        """Start the scheduler and the workers; return the scheduler address once they are all connected."""
        from distributed import Client

        self.procs.append(subprocess.Popen(
            [PYTHON, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
             '--scheduler-file', str(self.file)], env=self.env, stdout=subprocess.DEVNULL,
            stderr=open(self.log / 'scheduler.log', 'w')))
        deadline = time.monotonic() + 60
        while not self.file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert self.file.exists(), 'the scheduler did not start'
        for i in range(workers):
            worker = subprocess.Popen(
                [PYTHON, '-m', 'distributed.cli.dask_worker', '--scheduler-file', str(self.file), '--nthreads', '1',
                 '--no-nanny', '--no-dashboard', '--name', f'w{i}'], env=self.env, stdout=subprocess.DEVNULL,
                stderr=open(self.log / f'worker{i}.log', 'w'))
            self.procs.append(worker)
            self.workers.append(worker)
        address = json.loads(self.file.read_text())['address']
        with Client(address, timeout=30) as client:
            client.wait_for_workers(workers, timeout=60)
        return address

    def stop(self) -> None:
        """Terminate everything started here (killed if it does not end)."""
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
