# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A study on a SLURM machine: Dask workers as SLURM jobs (dask-jobqueue), then the study.

Run on the login node, from the project's venv, with ``pip install dask-jobqueue==0.9.0``::

    .venv/bin/python docs/cluster/slurm_study.py --jobs 4 --cores 32 -- --seeds 100 --out out/mc

Everything after ``--`` is passed to ``deepc-ros study``, with ``--scheduler`` set to the
scheduler this script starts. Each SLURM job runs ``--cores`` single-threaded worker processes
(one BLAS thread each) with the venv's Python, so the venv must be on a file system the compute
nodes mount; the script writes the runner's Dask settings into the venv's ``etc/dask/`` for
them. The jobs are cancelled when the study ends, fails or is interrupted. An example
(docs/cluster.md): not tested on the build machines, which have no SLURM.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    """Start the SLURM cluster, run ``deepc-ros study`` on it, close it; the study's exit code."""
    argv = sys.argv[1:] if argv is None else argv
    ours, study = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv \
        else (argv, [])
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=2, help="SLURM jobs (default 2)")
    p.add_argument("--cores", type=int, default=16, help="cores per job = workers per job")
    p.add_argument("--memory", default="32GB", help="memory per job (default 32GB)")
    p.add_argument("--walltime", default="01:00:00", help="time limit per job (HH:MM:SS)")
    p.add_argument("--partition", default=None, help="SLURM partition (queue)")
    p.add_argument("--account", default=None, help="SLURM account")
    args = p.parse_args(ours)
    if args.jobs < 1 or args.cores < 1:
        p.error(f"--jobs {args.jobs} --cores {args.cores}: expected >= 1 each")
    if not study:
        p.error("no study options after '--' (e.g. -- --seeds 100 --out out/mc100)")

    import dask
    from dask_jobqueue import SLURMCluster

    from deepc_ros.cli import main as deepc_ros_main
    from deepc_ros.studies import runner

    # what --dask-local's LocalCluster gets (runner.LOCAL_CLUSTER_CONFIG): for the scheduler,
    # which runs here, and, as a file in the venv's etc/dask/ that every Dask process of the
    # venv reads, for the nannies and workers of the jobs (the venv is on the shared file system)
    conf = Path(sys.prefix) / "etc" / "dask" / "deepc-ros.yaml"
    conf.parent.mkdir(parents=True, exist_ok=True)
    conf.write_text(runner.dask_config_yaml())
    with dask.config.set(runner.LOCAL_CLUSTER_CONFIG):
        cluster = SLURMCluster(
            cores=args.cores, processes=args.cores,  # one single-threaded worker per core
            memory=args.memory, walltime=args.walltime, queue=args.partition,
            account=args.account,
            python=sys.executable,  # the venv's Python on the compute nodes too
            job_script_prologue=["export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 "
                                 "MKL_NUM_THREADS=1"])
    try:
        cluster.scale(jobs=args.jobs)
        print(f"SLURM job script:\n{cluster.job_script()}", file=sys.stderr)
        # the runner waits for no worker: runs start as the jobs leave the queue
        return deepc_ros_main(["study", *study, "--scheduler", cluster.scheduler_address])
    finally:
        cluster.close()  # cancels the jobs


if __name__ == "__main__":
    sys.exit(main())
