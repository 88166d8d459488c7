#!/usr/bin/env bash
# Real-scheduler test of `rankine farm slurm` on a one-node Slurm cluster on loopback.
#
# Installs slurm-wlm when it is missing (needs root), starts slurmctld and slurmd with a config
# in a scratch folder, and checks, against the real scheduler:
#   1. the default shot (with whitewater) as a simulation job plus 3 mesh chunks and a
#      whitewater job: the simulation job is requeued mid-run and resumes; a mesh chunk is
#      requeued mid-way and completes without redoing its finished frames; every frame is meshed
#      exactly once; the cache, the meshes and the whitewater frames are byte-identical to a
#      local `rankine run` of the same pipeline;
#   2. a 3-variant study as a job array plus the chart job: study.csv and the charts are written;
#   3. a shot whose simulation fails: its mesh jobs are cancelled and no mesh is made.
# The daemons it started are stopped by pid on exit, also on failure.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
rankine="$repo/target/release/rankine"
# Always the current build (a no-op when nothing changed).
(cd "$repo" && cargo build --release --quiet)

missing=0
for c in slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
    command -v "$c" >/dev/null 2>&1 || missing=1
done
if ((missing)); then
    sudo=""
    if [[ "$(id -u)" != 0 ]]; then
        command -v sudo >/dev/null 2>&1 ||
            { echo "farm test: slurm-wlm is not installed and installing it needs root" >&2; exit 1; }
        sudo="sudo"
    fi
    echo "farm test: installing slurm-wlm"
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm >/dev/null 2>&1 ||
        { $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm >/dev/null; }
fi

work="$(mktemp -d /tmp/rankine-farm.XXXXXX)"
cluster="$work/cluster"
mkdir -p "$cluster"/{etc,state/ctld,state/d,log,run}
export SLURM_CONF="$cluster/etc/slurm.conf"
ok=0

fail() {
    echo "farm test: FAIL: $*" >&2
    exit 1
}

stop_cluster() {
    # Jobs first (slurmstepd outlives slurmd), then the daemons we started, by pid.
    scancel --user="$(id -un)" >/dev/null 2>&1 || true
    for _ in $(seq 50); do
        [[ -z "$(squeue -h -o %i 2>/dev/null)" ]] && break
        sleep 0.2
    done
    for d in slurmd slurmctld; do
        local f="$cluster/run/$d.pid"
        [[ -f "$f" ]] || continue
        local pid
        pid="$(cat "$f")"
        kill "$pid" 2>/dev/null || true
        for _ in $(seq 50); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.2
        done
        kill -9 "$pid" 2>/dev/null || true
    done
}

cleanup() {
    stop_cluster
    if ((ok)); then
        rm -rf "$work"
    else
        echo "farm test: left $work for inspection; daemon logs:" >&2
        tail -n 20 "$cluster"/log/*.log >&2 2>/dev/null || true
        for l in "$work"/*/*/farm/logs/*.log "$work"/*/out/studies/*/farm/logs/*.log; do
            [[ -f "$l" ]] && { echo "--- $l" >&2; tail -n 15 "$l" >&2; }
        done
    fi
}
trap cleanup EXIT

# Two free loopback ports for slurmctld and slurmd.
read -r ctld_port d_port < <(python3 - <<'PY'
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])
PY
)
host="$(hostname -s)"
user="$(id -un)"
# The node's memory must be declared, or every --mem request is refused (Slurm assumes 1 MB).
memory_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
cat >"$SLURM_CONF" <<EOF
ClusterName=rankine-ci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/none
CredType=cred/none
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,bf_interval=1
DependencyParameters=kill_invalid_depend
ReturnToService=2
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
StateSaveLocation=$cluster/state/ctld
SlurmdSpoolDir=$cluster/state/d
SlurmctldPidFile=$cluster/run/slurmctld.pid
SlurmdPidFile=$cluster/run/slurmd.pid
SlurmctldLogFile=$cluster/log/slurmctld.log
SlurmdLogFile=$cluster/log/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MailProg=/bin/true
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=$memory_mb State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 100); do
    [[ "$(sinfo -h -o %t 2>/dev/null)" == idle ]] && break
    sleep 0.2
done
[[ "$(sinfo -h -o %t)" == idle ]] || fail "the node did not come up: $(sinfo 2>&1)"
echo "farm test: cluster up (slurmctld :$ctld_port, slurmd :$d_port, $(nproc) CPUs)"

count() { # count DIR GLOB: files in DIR matching GLOB (0 while DIR does not exist)
    if [[ -d "$1" ]]; then find "$1" -name "$2" | wc -l; else echo 0; fi
}
job_id() { # job_id OUT NAME: the id recorded in OUT/farm/jobs.json
    python3 -c 'import json,sys; print(next(j["id"] for j in json.load(open(sys.argv[1]))["jobs"] if j["name"] == sys.argv[2]))' "$1/farm/jobs.json" "$2"
}
states() { # states ID: the JobState of the job (one line per array task)
    scontrol show job "$1" -o 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 | sort | uniq -c | awk '{print $1, $2}' | paste -sd, -
}
wait_done() { # wait_done TIMEOUT_S ID...: until Slurm lists none of the jobs as pending or running
    local timeout="$1"
    shift
    local ids
    ids="$(IFS=,; echo "$*")"
    for _ in $(seq $((timeout * 5))); do
        [[ -z "$(squeue -h -j "$ids" -o %i 2>/dev/null)" ]] && return 0
        sleep 0.2
    done
    squeue -j "$ids" >&2 || true
    fail "jobs $ids still queued after ${timeout} s"
}
requeue() { # requeue ID: requeue a running job or task and wait until it is pending again
    scontrol requeue "$1"
    # A task finishes the mesh in progress first (up to KillWait, 30 s, as COMPLETING).
    for _ in $(seq 450); do
        [[ "$(squeue -h -j "$1" -o %T 2>/dev/null)" == PENDING ]] && return 0
        sleep 0.1
    done
    fail "requeued job $1 did not return to the queue"
}
release() { # release ID: a requeued job is held for its credential lifetime (BeginTime, about
    # 2 min) unless told to start now. Not within the second of the requeue: slurmd compares
    # the new credential's creation time, in whole seconds, with the revocation time, and kills
    # a restart in the same second ("Job credential revoked"; seen once on a loaded machine).
    sleep 2
    scontrol update jobid="$1" starttime=now || fail "could not release job $1"
}

# --- 1. The default shot: simulate + 3 mesh chunks ------------------------------------------
shot="$work/shot"
mkdir -p "$shot"
for name in farm local; do
    sed -e "s|^scene = .*|scene = \"$repo/scenes/default_shot.toml\"|" \
        -e "s|^output = .*|output = \"$shot/$name\"|" \
        "$repo/pipelines/default.toml" >"$shot/$name.toml"
    printf '\n[whitewater]\nrate_scale = 50.0\n' >>"$shot/$name.toml"
done
(cd "$shot" && "$rankine" farm slurm farm.toml --cpus 1 --chunk 17) | tee "$shot/submit.log"
sim="$(job_id "$shot/farm" simulate)"
mesh="$(job_id "$shot/farm" mesh)"
ww="$(job_id "$shot/farm" whitewater)"
grep -q "squeue -j $sim,$mesh,$ww" "$shot/submit.log" || fail "submission did not print the watch line"
last=50
chunk_tasks=3

# The local reference runs meanwhile (the cluster's jobs take one core each).
"$rankine" run "$shot/local.toml" --quiet --threads 1 >"$shot/local.log" 2>&1 &
local_pid=$!

# Requeue the simulation once it has written 5 frames: it must stop on a complete frame and
# resume from there.
frames="$shot/farm/cache/frames"
for _ in $(seq 600); do
    n=$(count "$frames" 'frame_*.ply')
    ((n >= 5)) && break
    sleep 0.1
done
((n >= 5 && n <= last)) || fail "simulation: $n frames before the requeue"
requeue "$sim"
release "$sim"
echo "farm test: simulation requeued after $n frames"

# Requeue mesh chunk 1 (frames 17..33) once it has written some of its frames but not all.
meshes="$shot/farm/meshes"
caught=0
for _ in $(seq 3000); do
    n=0
    for f in $(seq 17 33); do
        [[ -f "$meshes/$(printf 'fluid_%04d.ply' "$f")" ]] && n=$((n + 1))
    done
    if ((n >= 2 && n < 17)); then
        caught=1
        break
    fi
    ((n >= 17)) && break
    sleep 0.05
done
((caught)) || fail "mesh chunk 1 finished ($n frames) before it could be requeued mid-way"
requeue "${mesh}_1"
# What chunk 1 finished before the requeue, recorded before it may run again.
before="$(cd "$meshes" && for f in $(seq 17 33); do
    p=$(printf 'fluid_%04d.ply' "$f")
    if [[ -f $p ]]; then stat -c '%n %i' "$p"; fi
done)"
release "${mesh}_1"
echo "farm test: mesh chunk 1 requeued after $(echo "$before" | wc -l) of its 17 frames"

wait_done 600 "$sim" "$mesh" "$ww"
wait "$local_pid" || { cat "$shot/local.log" >&2; fail "local rankine run failed"; }
[[ "$(states "$sim")" == "1 COMPLETED" ]] || fail "simulate job: $(states "$sim")"
[[ "$(states "$mesh")" == "$chunk_tasks COMPLETED" ]] || fail "mesh jobs: $(states "$mesh")"
[[ "$(states "$ww")" == "1 COMPLETED" ]] || fail "whitewater job: $(states "$ww")"
grep -q "stopped on request after frame" "$shot/farm/farm/logs/simulate.log" ||
    fail "the requeued simulation did not stop on a complete frame"
grep -q "restart 1" "$shot/farm/farm/logs/simulate.log" || fail "the simulation did not restart"

# Every frame meshed exactly once: one file per frame, no temporary left, and the frames
# chunk 1 had finished before the requeue were not written again (same inode).
count=$(find "$meshes" -name 'fluid_*.ply' | wc -l)
((count == last + 1)) || fail "$count meshes for $((last + 1)) frames"
[[ -z "$(find "$meshes" -name '.*tmp*')" ]] || fail "temporary files left in $meshes"
after="$(cd "$meshes" && echo "$before" | while read -r p _; do stat -c '%n %i' "$p"; done)"
[[ "$before" == "$after" ]] || fail "frames finished before the requeue were meshed again"
grep -q "restart 1" "$shot/farm/farm/logs/mesh_1.log" || fail "mesh chunk 1 did not restart"
skipped=$(grep -o '[0-9]* skipped' "$shot/farm/farm/logs/mesh_1.log" | tail -1 | cut -d' ' -f1)
((skipped >= $(echo "$before" | wc -l))) || fail "the requeued chunk skipped only $skipped frames"

# Identical to the local run.
for f in "$shot/local/cache/frames"/*.ply; do
    cmp -s "$f" "$shot/farm/cache/frames/$(basename "$f")" || fail "cache frame $(basename "$f") differs"
done
for f in "$shot/local/meshes"/*.ply; do
    cmp -s "$f" "$meshes/$(basename "$f")" || fail "mesh $(basename "$f") differs"
done
n_local=$(find "$shot/local/meshes" -maxdepth 1 -name 'fluid_*.ply' | wc -l)
((n_local == last + 1)) || fail "the local run has $n_local meshes"
n_ww=0
for f in "$shot/local/whitewater"/ww_*.ply; do
    cmp -s "$f" "$shot/farm/whitewater/$(basename "$f")" || fail "whitewater frame $(basename "$f") differs"
    n_ww=$((n_ww + 1))
done
((n_ww == last + 1)) || fail "the local run has $n_ww whitewater frames"
cmp -s "$shot/local/whitewater/stats.csv" "$shot/farm/whitewater/stats.csv" || fail "whitewater stats.csv differs"
# The solids (render meshes and poses) copied by the chunks equal the local run's.
diff -r "$shot/local/meshes/solids" "$meshes/solids" >/dev/null || fail "the farm's solids differ from the local run's"
"$rankine" farm status "$shot/farm" --check | tee "$shot/status.log"
grep -q "whitewater: 51/51 frames, complete" "$shot/status.log" || fail "farm status does not report the whitewater"
echo "farm test: shot OK (51 frames, 3 chunks, whitewater, requeues survived, identical to rankine run)"

# --- 2. A 3-variant study --------------------------------------------------------------------
study="$work/study"
mkdir -p "$study"
(cd "$study" && "$rankine" farm slurm "$here/study.toml" --cpus 1)
sout="$study/out/studies/farm_ci"
variants="$(job_id "$sout" variants)"
charts="$(job_id "$sout" charts)"
wait_done 600 "$variants" "$charts"
[[ "$(states "$variants")" == "3 COMPLETED" ]] || fail "variant tasks: $(states "$variants")"
[[ "$(states "$charts")" == "1 COMPLETED" ]] || fail "chart job: $(states "$charts")"
rows=$(tail -n +2 "$sout/study.csv" | grep -c ',ok,')
((rows == 3)) || fail "study.csv has $rows finished variants, expected 3"
for c in energy.png energy.svg; do
    [[ -s "$sout/charts/$c" ]] || fail "chart $c missing"
done
"$rankine" farm status "$sout" --check
echo "farm test: study OK (3 variants, study.csv and charts written)"

# --- 3. A failing simulation cancels its dependants -----------------------------------------
broken="$work/broken"
mkdir -p "$broken"
printf 'scene = "%s"\noutput = "%s"\n' "$here/unstable_scene.toml" "$broken/out" >"$broken/pipe.toml"
(cd "$broken" && "$rankine" farm slurm pipe.toml --cpus 1 --chunk 4)
bsim="$(job_id "$broken/out" simulate)"
bmesh="$(job_id "$broken/out" mesh)"
wait_done 300 "$bsim" "$bmesh"
[[ "$(states "$bsim")" == "1 FAILED" ]] || fail "broken simulation: $(states "$bsim")"
[[ "$(states "$bmesh")" == *CANCELLED* && "$(states "$bmesh")" != *COMPLETED* ]] ||
    fail "mesh jobs of a failed simulation: $(states "$bmesh")"
[[ -z "$(find "$broken/out" -name 'fluid_*')" ]] || fail "meshes were made from a broken cache"
grep -q "unstable" "$broken/out/farm/logs/simulate.log" || fail "the failure is not explained in the log"
[[ -f "$broken/out/cache/frames/frame_0000.ply" ]] || fail "the good frame 0 was not kept"
if "$rankine" farm status "$broken/out" --check >/dev/null; then fail "a broken shot reported complete"; fi
echo "farm test: failing simulation OK (mesh jobs cancelled, no meshes, frame 0 kept)"

ok=1
echo "farm test: all passed"
