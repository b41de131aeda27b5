#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for trying find-scans.sbatch before a real
# cluster and for the tests (tests/scale.rs) and `make bench-scale`: munged, slurmctld and
# slurmd from Debian's packages (slurmctld, slurmd, slurm-client, munge; `make
# system-packages` installs them), run as this user's own processes on the loopback address
# only, with every file under one state folder.
#
#   scripts/slurm/local-cluster.sh start DIR   # prints the SLURM_CONF to export
#   SLURM_CONF=DIR/slurm.conf sbatch --array=0-3 scripts/slurm/find-scans.sbatch …
#   scripts/slurm/local-cluster.sh stop DIR    # stops the three daemons by their pids, removes DIR
#
# start refuses a DIR that exists (it would be another cluster's), writes DIR/slurm.conf
# (one node of this machine's cores and memory, one partition, two free TCP ports on
# 127.0.0.1), a fresh munge key, starts the daemons in the foreground mode under this
# script's background jobs (their pids in DIR/pids) and waits, bounded, until the node takes
# jobs. stop is safe to run twice and on a half-started DIR. Needs no systemd and no
# /etc/slurm: nothing outside DIR is read or written.
set -euo pipefail

usage() {
    echo "usage: local-cluster.sh start DIR | stop DIR" >&2
    exit 2
}
[ $# -eq 2 ] || usage
cmd=$1 dir=$2

need() {
    for p in "$@"; do
        command -v "$p" > /dev/null || {
            echo "local-cluster: $p not found: install Debian's slurmctld, slurmd, slurm-client and munge (make system-packages)" >&2
            exit 1
        }
    done
}

# A TCP port nothing listens on now (the kernel's choice).
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

stop() {
    [ -d "$dir" ] || return 0
    if [ -f "$dir/pids" ]; then
        # slurmd first (its job steps end with it), then the controller, then munged.
        for name in slurmd slurmctld munged; do
            pid=$(awk -v n="$name" '$1 == n { print $2 }' "$dir/pids")
            [ -n "$pid" ] || continue
            kill "$pid" 2> /dev/null || continue
            for _ in $(seq 100); do
                kill -0 "$pid" 2> /dev/null || break
                sleep 0.1
            done
            kill -9 "$pid" 2> /dev/null || true
        done
    fi
    rm -rf "$dir"
}

start() {
    need munged slurmctld slurmd sbatch sinfo
    if [ -e "$dir" ]; then
        echo "local-cluster: $dir exists: stop that cluster first (local-cluster.sh stop $dir) or choose another folder" >&2
        exit 1
    fi
    mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
    dir=$(cd "$dir" && pwd)
    chmod 700 "$dir/munge"
    head -c 1024 /dev/urandom > "$dir/munge/munge.key"
    chmod 400 "$dir/munge/munge.key"
    local cpus mem user host ctld_port d_port
    cpus=$(nproc)
    # MiB, a tenth held back: slurmd drains a node that has less than it is said to have.
    mem=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
    user=$(id -un)
    host=$(hostname -s)
    ctld_port=$(free_port)
    d_port=$(free_port)
    while [ "$d_port" = "$ctld_port" ]; do d_port=$(free_port); done
    cat > "$dir/slurm.conf" << EOF
# Written by scripts/slurm/local-cluster.sh: one node, this machine, loopback only.
ClusterName=findlocal
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
MinJobAge=3600
MpiDefault=none
ReturnToService=2
NodeName=findnode NodeAddr=127.0.0.1 NodeHostname=localhost CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=find Nodes=findnode Default=YES MaxTime=INFINITE State=UP
EOF
    : > "$dir/pids"
    munged --foreground --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed" > "$dir/munged.out" 2>&1 &
    echo "munged $!" >> "$dir/pids"
    for _ in $(seq 100); do
        [ -S "$dir/munge/munge.socket" ] && break
        sleep 0.1
    done
    export SLURM_CONF=$dir/slurm.conf
    slurmctld -D -f "$SLURM_CONF" > "$dir/slurmctld.out" 2>&1 &
    echo "slurmctld $!" >> "$dir/pids"
    slurmd -D -f "$SLURM_CONF" -N findnode > "$dir/slurmd.out" 2>&1 &
    echo "slurmd $!" >> "$dir/pids"
    # Bounded: the node idle within 60 s, or the logs say why not.
    for _ in $(seq 600); do
        state=$(sinfo -h -N -n findnode -o %T 2> /dev/null || true)
        case $state in
            idle*) echo "$SLURM_CONF"; return 0 ;;
        esac
        sleep 0.1
    done
    echo "local-cluster: the node did not come up within 60 s (state '${state:-none}'); the logs:" >&2
    tail -n 20 "$dir"/*.log "$dir"/*.out "$dir/munge/munged.log" >&2 2> /dev/null || true
    stop
    exit 1
}

case $cmd in
    start) start ;;
    stop) stop ;;
    *) usage ;;
esac
