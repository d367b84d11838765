#!/bin/bash
# A Slurm job array of vbi workers that pull batches from a vbi-server and leave when its queue
# has been empty for a while. The nodes need no shared filesystem: each worker rebuilds its
# inputs from what the server sends, and the token comes from a file readable by the job.
#
#   VBI_SERVER=http://server.example:8080 VBI_WORKER_TOKEN_FILE=$HOME/.vbi/worker-token \
#     sbatch --array=0-31 docker/slurm/vbi-workers.sbatch
#
# Environment (sbatch passes the submitting shell's environment to the job):
#   VBI_SERVER                  URL of the server, reachable from the compute nodes (required)
#   VBI_WORKER_TOKEN_FILE       file whose first line is the server's worker token (required)
#   VBI_EXIT_WHEN_IDLE_SECONDS  how long a worker waits for work before it leaves [120]
#   VBI_WORKER                  the vbi-worker executable [vbi-worker on PATH]
#SBATCH --job-name=vbi-workers
#SBATCH --array=0-7
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --time=12:00:00
#SBATCH --output=vbi-worker-%A_%a.log
set -euo pipefail
: "${VBI_SERVER:?set VBI_SERVER to the vbi-server URL}"
: "${VBI_WORKER_TOKEN_FILE:?set VBI_WORKER_TOKEN_FILE to the worker token file}"
exec "${VBI_WORKER:-vbi-worker}" run \
    --server "$VBI_SERVER" \
    --token-file "$VBI_WORKER_TOKEN_FILE" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --name "slurm-${SLURM_ARRAY_JOB_ID:-0}-${SLURM_ARRAY_TASK_ID:-0}" \
    --exit-when-idle-seconds "${VBI_EXIT_WHEN_IDLE_SECONDS:-120}"
