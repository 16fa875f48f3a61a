"""A one-node SLURM cluster on this machine, for the scale-out test (Debian's slurm-wlm).

Everything lives in a temporary folder: ``slurm.conf`` (found through ``SLURM_CONF``), state,
spool, logs and pid files; munge is started when it is not running. ``stop()`` ends both
daemons by their pid files.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

CONF = """ClusterName=focus
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
SlurmctldPort={ctl_port}
SlurmdPort={d_port}
AuthType=auth/munge
StateSaveLocation={root}/state
SlurmdSpoolDir={root}/spool
SlurmctldPidFile={root}/slurmctld.pid
SlurmdPidFile={root}/slurmd.pid
SlurmctldLogFile={root}/slurmctld.log
SlurmdLogFile={root}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName={host} CPUs={cpus} RealMemory=8000 State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


def available() -> bool:
    """Whether the SLURM and munge binaries are installed."""
    return all(shutil.which(b) for b in ("slurmctld", "slurmd", "sbatch", "sinfo", "scancel", "munged"))


def _munge() -> None:
    if subprocess.run(["pgrep", "-x", "munged"], capture_output=True).returncode == 0:
        return
    key = Path("/etc/munge/munge.key")
    if not key.is_file():
        key.parent.mkdir(parents=True, exist_ok=True)
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
    for d in ("/run/munge", "/var/log/munge", "/var/lib/munge"):
        Path(d).mkdir(parents=True, exist_ok=True)
    subprocess.run(["munged", "--force"], check=True, capture_output=True)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """Start with ``Cluster(root)``; ``env`` holds ``SLURM_CONF`` for commands."""

    def __init__(self, root: Path, wait_s: float = 30.0):
        self.root = Path(root)
        for d in ("state", "spool"):
            (self.root / d).mkdir(parents=True, exist_ok=True)
        host = socket.gethostname().split(".")[0]
        conf = CONF.format(host=host, root=self.root, cpus=os.cpu_count() or 1,
                           ctl_port=_free_port(), d_port=_free_port())
        (self.root / "slurm.conf").write_text(conf)
        self.env = {**os.environ, "SLURM_CONF": str(self.root / "slurm.conf")}
        _munge()
        subprocess.run(["slurmctld", "-c"], env=self.env, check=True, capture_output=True)
        subprocess.run(["slurmd", "-c"], env=self.env, check=True, capture_output=True)
        deadline = time.time() + wait_s
        while time.time() < deadline:
            out = subprocess.run(["sinfo", "-h", "-o", "%t"], env=self.env, capture_output=True, text=True)
            if out.stdout.strip() in ("idle", "mix", "alloc"):
                return
            time.sleep(0.5)
        self.stop()
        raise RuntimeError(f"the one-node SLURM did not come up: {(self.root / 'slurmctld.log').read_text()[-500:]}")

    def jobs(self) -> list[str]:
        """Job ids SLURM still knows (pending or running)."""
        out = subprocess.run(["squeue", "-h", "-o", "%i"], env=self.env, capture_output=True, text=True)
        return out.stdout.split()

    def stop(self) -> None:
        for name in ("slurmd.pid", "slurmctld.pid"):
            pid = self.root / name
            if pid.is_file():
                try:
                    os.kill(int(pid.read_text().strip()), 15)
                except (ProcessLookupError, ValueError):
                    pass
