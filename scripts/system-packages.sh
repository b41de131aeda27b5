#!/usr/bin/env bash
# Installs the Debian packages the real-scheduler tests need (tests/scale.rs): Slurm's
# controller, node daemon and clients, munge (Slurm's authentication), GNU parallel; and
# Chromium and Node.js, which the viewer's build and test use (scripts/web-page.sh,
# tests/web.rs). `make test` runs it (through `make system-packages`); it does nothing
# when every program is there. As root it runs apt-get itself, else through `sudo -n` when that needs no password;
# otherwise it says what to install and leaves the tests to skip them (they fail under CI).
# The packages' own services are not started (a policy-rc.d refuses them while installing):
# the tests start their own daemons on the loopback address (scripts/slurm/local-cluster.sh).
set -euo pipefail

# program → the Debian package that has it (only the missing ones are installed: a node
# from elsewhere, with its own npm, is left alone).
declare -A package_of=(
    [slurmctld]=slurmctld [slurmd]=slurmd [sbatch]=slurm-client [squeue]=slurm-client
    [scontrol]=slurm-client [sinfo]=slurm-client [munged]=munge [parallel]=parallel
    [chromium]=chromium [node]=nodejs [npm]=npm
)
missing=()
packages=()
for p in "${!package_of[@]}"; do
    if ! command -v "$p" > /dev/null; then
        missing+=("$p")
        [[ " ${packages[*]} " == *" ${package_of[$p]} "* ]] || packages+=("${package_of[$p]}")
    fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then
    as_root=()
elif command -v sudo > /dev/null && sudo -n true 2> /dev/null; then
    as_root=(sudo -n)
else
    echo "system-packages: ${missing[*]} not found and this user cannot install packages: run, as root, apt-get install ${packages[*]} (the Slurm, GNU parallel and browser tests skip until then)" >&2
    exit 0
fi
if ! command -v apt-get > /dev/null; then
    echo "system-packages: ${missing[*]} not found and there is no apt-get: install Slurm (slurmctld, slurmd, the clients), munge, GNU parallel, Chromium and Node.js with this system's packages (the Slurm, GNU parallel and browser tests skip until then)" >&2
    exit 0
fi
echo "system-packages: installing ${packages[*]} (for ${missing[*]})" >&2
# Services are not started by the packages' scripts while this file exists; ours is removed
# afterwards, one that was there before is left alone.
policy=/usr/sbin/policy-rc.d
ours=0
if [ ! -e "$policy" ]; then
    printf '#!/bin/sh\nexit 101\n' | "${as_root[@]}" tee "$policy" > /dev/null
    "${as_root[@]}" chmod 755 "$policy"
    ours=1
fi
cleanup() {
    if [ "$ours" = 1 ]; then "${as_root[@]}" rm -f "$policy"; fi
}
trap cleanup EXIT
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -q > /dev/null
"${as_root[@]}" apt-get install -y -q --no-install-recommends "${packages[@]}" > /dev/null
