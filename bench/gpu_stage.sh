#!/usr/bin/env bash
# Chained GPU training for the shipped policies; each stage fits one 10-minute device call and
# resumes what the previous stage left in /tmp/runs (kept while the machine stays warm).
#   bash bench/gpu_stage.sh first|second|third|pretrain-both      results → $OUT
#   bash bench/gpu_stage.sh pre-pair | transfer-pair | solo-ratio | bouts     both sports side by side on one GPU
#   SPORT=boxing TR_MIN=8 bash bench/gpu_stage.sh transfer-one                one sport's transfer alone
#   bash bench/gpu_stage.sh transfer-new      both sports afresh from the 240 Hz decoders, with bouts inside training
#   bash bench/gpu_stage.sh boxing-ab         boxing afresh, the paper's reward against the falls-lose terms side by side
#   bash bench/gpu_stage.sh boxing-fl         the falls-lose boxing arm alone (needs its store: it does not start fresh)
#   bash bench/gpu_stage.sh boxing-fl-ab      that arm against a branch of it with positive-sum touches (WR=0.5), side by side
#   bash bench/gpu_stage.sh boxing-lowlr-ab   that arm beside a branch from its best players at a constant small rate (LR=2e-5)
#   bash bench/gpu_stage.sh boxing-lowlr-blue two branches from its best players at that rate: both seats learn, and blue alone (red frozen)
#   bash bench/gpu_stage.sh boxing-br         alternating best responses: blue's branch resumed beside red learning against blue's best
#   bash bench/gpu_stage.sh boxing-mirror     a blue that punches: blue from the shipped red's weights, alone against that red frozen
#   bash bench/gpu_stage.sh fencing-br        the fencers' best responses: blue alone against the shipped red, and red alone against blue
#   bash bench/gpu_stage.sh fencing-br-pot    the same with the potential close term (w_close 1) and the authors' ±10 match reward
# The *-pair stages train boxing and fencing as two processes at once: a run of 4096 worlds leaves
# the GPU partly idle between kernel launches, so two runs share it well (samples/s of each run is
# then lower than alone; `solo-ratio` measures one run alone against `bench` in the same call).
# Boxing trains on the built-in clips unless BOX_MOTION=FILE names a clip file (git-ignored; carry it), e.g.
#   warpduel motion import ../shared/mocap/cmu_boxing/bvh/13_17.bvh ../shared/mocap/cmu_boxing/bvh/13_18.bvh \
#   --mirror --smooth 0.04 -o .data/boxing_cmu_s04.npz
# (on that CMU set every episode ended at the 1 s low-reward termination in the H100 runs, so start from
# the built-in clips, whose mean pose earns far more: bench/results/NOTES.md#open-loop-tracking.)
# Minutes per training step come from PRE_MIN / TR_MIN (defaults below). Each run resumes, in this
# order: /tmp/runs/NAME (the machine is still warm: exact), the campaign store campaign/gpu/NAME
# (tracked in git; a compact warm restart), else it starts fresh; after training it comes back as
# a compact store in $OUT/store_NAME.tar.part* (rm -rf campaign/gpu/NAME && cat store_NAME.tar.part* | tar -x, then commit).
# LATEST=1 also brings back the exact latest.pt in 15 MB parts. CALL_S=SECONDS (what the device call has
# left when this script starts, e.g. 570 after a 15 s unpack) shortens the training so that the store is
# packed and back in $OUT before the call ends (PACK_S, default 60 s, is kept for that).
set -uo pipefail
# On a fresh machine the first iterations carry ~3 min of start-up (session 32: 228 s for the first 10 of
# fencing-br, 3.4 s an iteration after): say how big Warp's kernel cache then is, to judge carrying it.
trap 'c=$(python3 -c "import warp as wp; wp.init(); print(wp.config.kernel_cache_dir)" 2>/dev/null | tail -1);
  [ -d "$c" ] && echo "warp kernel cache: $(du -sh "$c" | cut -f1), $(find "$c" -maxdepth 1 -mindepth 1 | wc -l) modules ($c)"' EXIT
OUT=${OUT:-/tmp/out}; R=${RUNS:-/tmp/runs}; mkdir -p "$OUT" "$R"
W=${W:-"python3 -P -m warpduel.cli"}; DEV=${DEV:-cuda}  # DEV=cpu EXTRA="--worlds 4 ..." tries a stage on the CPU
PRE=assets/configs/pretrain-short.toml; TR=assets/configs/transfer-short.toml

bring_back() {  # run dir → $OUT/NAME.tar (config, metrics, summary, log; the small checkpoints only where
  # the run has no store to pack) + the store in 15 MB parts + latest.pt parts. The device tool brings back
  # at most 8 files of 16 MiB each, 64 MiB in all, so nothing travels twice and every big file is split.
  local src=$1 name=$2 tmp; tmp=$(mktemp -d); mkdir -p "$tmp/$name"
  cp "$src"/config.toml "$src"/metrics.jsonl "$src"/track.json "$OUT/$name.log" "$tmp/$name/" 2>/dev/null
  [ -f "$src/checkpoints/latest.pt" ] || for f in "$src"/checkpoints/{decoder,player_red,player_blue,player_shared}.pt; do
    [ -f "$f" ] && cp "$f" "$tmp/$name/"; done
  python3 bench/run_summary.py "$src" --every ${EVERY:-10} "--keys=${KEYS:-}" 2>&1 | tee "$tmp/$name/summary.jsonl" | tail -4
  tar -C "$tmp" -cf "$OUT/$name.tar" "$name" && rm -f "$OUT/$name.log"
  # the store as one tar in parts (the device tool does not bring back folders that deep):
  # cat store_NAME.tar.part* | tar -x in the repo root
  [ -f "$src/checkpoints/latest.pt" ] && $W campaign pack "$src" "$tmp/campaign/gpu/$name" | tail -1 \
    && rm -f "$tmp/campaign/gpu/$name/.lock" && tar -C "$tmp" -cf - "campaign/gpu/$name" | split -b 15M -d - "$OUT/store_$name.tar.part"
  [ -n "${LATEST:-}" ] && [ -f "$src/checkpoints/latest.pt" ] && split -b 15M -d "$src/checkpoints/latest.pt" "$OUT/$name.latest.pt.part"
  rm -rf "$tmp"
}

train() {  # KIND SPORT NAME MINUTES ARGS... : start or resume
  local kind=$1 sport=$2 name=$3 minutes=$4; shift 4
  [ ! -f "$R/$name/config.toml" ] && [ -f "campaign/gpu/$name/config.toml" ] && cp -r "campaign/gpu/$name" "$R/$name"
  # a resumed run keeps its saved settings (sport, worlds, recipe): only a fresh one gets the arguments
  # (RESUME_EXTRA: changes a resume may make, e.g. "--worlds 4096 --set ppo.steps_per_env=12" for a CPU store)
  local args=(--sport "$sport" "$@" ${EXTRA:-}); [ -f "$R/$name/config.toml" ] && args=(--resume ${RESUME_EXTRA:-})
  local kill_s=$(( ${minutes%.*} * 60 + 150 ))
  if [ -n "${CALL_S:-}" ]; then  # what is left of the device call, less packing and bringing back the store
    local left=$(( CALL_S - SECONDS - ${PACK_S:-60} ))
    [ "$left" -lt "$kill_s" ] && kill_s=$left
    # ~90 s of it go to starting up (worlds, kernels) and the iteration running when the limit comes
    minutes=$(awk -v m="$minutes" -v l="$left" 'BEGIN { t = (l - 90) / 60; printf "%.2f", (t < m ? t : m) }')
  fi
  if awk -v m="$minutes" 'BEGIN { exit !(m >= 0.5) }'; then
    timeout "$kill_s" $W "$kind" --device "$DEV" --run-dir "$R/$name" \
      --iterations 100000 --time-limit "$minutes" "${args[@]}" > "$OUT/$name.log" 2>&1
    echo "$name rc $? (time limit $minutes min)"; tail -c 600 "$OUT/$name.log"; echo
  else
    echo "$name: no time left to train in this call (CALL_S=$CALL_S); packing what it has"; : > "$OUT/$name.log"
  fi
  # the issue's reward / episode targets, read with the mean action (training metrics include the noise)
  [ "$kind" = pretrain ] && timeout 120 $W track "$R/$name" --worlds ${TRACK_WORLDS:-1024} --seconds ${TRACK_S:-20} --device "$DEV" --json \
    > "$R/$name/track.json" 2>/dev/null && cat "$R/$name/track.json"
  bring_back "$R/$name" "$name"
}

src() {  # the pretrain run a transfer starts from: this machine's, else PRE_SRC/NAME (e.g. PRE_SRC=campaign/cpu:
  # the CPU lineages' decoders), else the GPU campaign store
  if [ -f "$R/$1/config.toml" ]; then echo "$R/$1"; elif [ -n "${PRE_SRC:-}" ]; then echo "$PRE_SRC/$1"; else echo "campaign/gpu/$1"; fi
}

bouts() {  # SPORT RED BLUE N NAME
  timeout 240 $W fight --sport "$1" --red "$2" --blue "$3" --bouts "$4" --device "$DEV" --json ${FIGHT_EXTRA:-} > "$OUT/$5.jsonl" 2>"$OUT/$5.err"
  echo "$5 rc $?"; tail -c 300 "$OUT/$5.err"; python3 bench/bout_stats.py < "$OUT/$5.jsonl" | tee "$OUT/$5.stats.json"
}

case ${1:-} in
  first)
    timeout ${SMOKE_S:-240} python3 bench/gpu_imitation_smoke.py 4096 60 2>&1 | tee "$OUT/smoke.txt" | tail -5
    timeout 150 $W bench --sport boxing --worlds 4096 --players 1 --json 2>&1 | tail -1 | tee "$OUT/bench_p1.jsonl"
    train pretrain boxing pre_boxing "${PRE_MIN:-5}" --motion .data/boxing_cmu.npz --config $PRE
    timeout 150 $W transfer --sport boxing --from "$R/pre_boxing" --worlds 1024 --iterations 1 --device cuda \
      --run-dir "$R/tr_smoke" --config $TR --set ppo.steps_per_env=16 > "$OUT/tr_smoke.log" 2>&1
    echo "tr_smoke rc $?"; tail -c 1500 "$OUT/tr_smoke.log" ;;
  second)
    train pretrain fencing pre_fencing "${PRE_MIN:-4}" --config $PRE
    KEYS=red/reward_mean,blue/reward_mean train transfer boxing tr_boxing "${TR_MIN:-3}" --from "$R/pre_boxing" --config $TR ;;
  third)
    KEYS=red/reward_mean,blue/reward_mean train transfer fencing tr_fencing "${TR_MIN:-3}" --from "$R/pre_fencing" --config $TR
    for s in boxing fencing; do
      bouts $s "$R/tr_$s/checkpoints/player_red.pt" "$R/tr_$s/checkpoints/player_blue.pt" 100 bouts_$s
      bouts $s random random 100 bouts_${s}_random
    done ;;
  pre-pair)
    train pretrain boxing pre_boxing "${PRE_MIN:-5}" ${BOX_MOTION:+--motion "$BOX_MOTION"} --config $PRE > "$OUT/pb.txt" &
    train pretrain fencing pre_fencing "${PRE_MIN:-5}" --config $PRE > "$OUT/pf.txt" &
    wait; cat "$OUT/pb.txt" "$OUT/pf.txt"; rm -f "$OUT/pb.txt" "$OUT/pf.txt" ;;
  transfer-pair)
    export KEYS=red/reward_mean,blue/reward_mean
    # opponent pool for both; fencing also trains from closer starts (1-4 m) so the players meet
    train transfer boxing tr_boxing "${TR_MIN:-5}" --from "$(src pre_boxing)" --config $TR --pool-size 4 > "$OUT/tb.txt" &
    train transfer fencing tr_fencing "${TR_MIN:-5}" --from "$(src pre_fencing)" --config $TR --pool-size 4 \
      --set fencing.start_distance_range=2.0 > "$OUT/tf.txt" &
    wait; cat "$OUT/tb.txt" "$OUT/tf.txt"; rm -f "$OUT/tb.txt" "$OUT/tf.txt" ;;
  transfer-new)  # both sports afresh from the converged 240 Hz decoders (campaign/gpu/pre_*, 2026-12-24) as
    # tr240_SPORT, judged by bouts inside training from the official distance; starts widen to it
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    EV="--set eval.every=${EVAL_EVERY:-20} --set eval.bouts=16 --set eval.duration_s=20"
    train transfer boxing tr240_boxing "${TR_MIN:-5}" --from "$(src pre_boxing)" --config $TR --pool-size 4 $EV \
      --set boxing.start_distance_range=0.75 --set schedule.start_widen_from=100 --set schedule.start_widen_iters=600 > "$OUT/tb.txt" &
    train transfer fencing tr240_fencing "${TR_MIN:-5}" --from "$(src pre_fencing)" --config $TR --pool-size 4 $EV \
      --set fencing.start_distance_range=2.0 --set schedule.start_widen_from=100 --set schedule.start_widen_iters=600 > "$OUT/tf.txt" &
    wait; cat "$OUT/tb.txt" "$OUT/tf.txt"; rm -f "$OUT/tb.txt" "$OUT/tf.txt" ;;
  boxing-ab)  # boxing afresh from the 240 Hz decoder, two arms side by side on the same budget: the paper's
    # reward (tr240_boxing) against the terms that make falling lose (tr240_boxing_fl, campaign/configs/
    # boxing-falls-lose.toml, but with the clip's start velocities as the bouts have them), judged by eval/
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    EV="--set eval.every=${EVAL_EVERY:-20} --set eval.bouts=16 --set eval.duration_s=20"
    ST="--set boxing.start_distance_range=0.75 --set schedule.start_widen_from=100 --set schedule.start_widen_iters=600"
    train transfer boxing tr240_boxing "${TR_MIN:-5}" --from "$(src pre_boxing)" --config $TR --pool-size 4 $EV $ST > "$OUT/ta.txt" &
    train transfer boxing tr240_boxing_fl "${TR_MIN:-5}" --from "$(src pre_boxing)" --config $TR --pool-size 4 $EV $ST \
      --set boxing.w_fall=100 --set boxing.w_knockdown=150 --set boxing.close_shaping=potential --set boxing.w_close=5 \
      --set boxing.close_k=1.0 > "$OUT/tb.txt" &
    wait; cat "$OUT/ta.txt" "$OUT/tb.txt"; rm -f "$OUT/ta.txt" "$OUT/tb.txt" ;;
  boxing-fl)  # the falls-lose arm of boxing-ab alone (the paper arm answered its question in session 27):
    # a run alone gets ~2.4x the samples/s of a pair; an evaluation every 60 iterations is ~10 % of the time
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    [ -f "$R/tr240_boxing_fl/config.toml" ] || [ -f campaign/gpu/tr240_boxing_fl/config.toml ] \
      || { echo "boxing-fl resumes campaign/gpu/tr240_boxing_fl: carry that store"; exit 2; }
    RESUME_EXTRA="${RESUME_EXTRA:-} --set eval.every=${EVAL_EVERY:-60}" train transfer boxing tr240_boxing_fl "${TR_MIN:-8}" \
      --from "$(src pre_boxing)" --config $TR --pool-size 4 ;;
  boxing-fl-ab)  # the falls-lose arm (A) against a branch of it whose touches are positive-sum (B,
    # boxing.w_received = WR, default 0.5: being hit costs half what landing pays), side by side from the
    # same store; B starts as a copy of A's store the first time and resumes itself after that
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    [ -f "$R/tr240_boxing_fl/config.toml" ] || [ -f campaign/gpu/tr240_boxing_fl/config.toml ] \
      || { echo "boxing-fl-ab resumes campaign/gpu/tr240_boxing_fl: carry that store"; exit 2; }
    b=tr240_boxing_fl_wr; [ -f "$R/$b/config.toml" ] || [ -f "campaign/gpu/$b/config.toml" ] \
      || cp -r "$( [ -f "$R/tr240_boxing_fl/config.toml" ] && echo "$R" || echo campaign/gpu )/tr240_boxing_fl" "$R/$b"
    EV="--set eval.every=${EVAL_EVERY:-60}"
    RESUME_EXTRA="${RESUME_EXTRA:-} $EV" train transfer boxing tr240_boxing_fl "${TR_MIN:-8}" --from "$(src pre_boxing)" > "$OUT/ta.txt" &
    RESUME_EXTRA="${RESUME_EXTRA:-} $EV --set boxing.w_received=${WR:-0.5}" train transfer boxing $b "${TR_MIN:-8}" \
      --from "$(src pre_boxing)" > "$OUT/tb.txt" &
    wait; cat "$OUT/ta.txt" "$OUT/tb.txt"; rm -f "$OUT/ta.txt" "$OUT/tb.txt" ;;
  boxing-lowlr-ab)  # the falls-lose arm resumed (A) beside a branch from its best players (C: the shipped
    # boxers, checkpoints/best/) at a constant small rate (LR, default 2e-5): on the CPU a constant 1e-5
    # kept such a branch at the shipped level for 60 iterations where the adaptive rate lost it in 20-40
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    a=tr240_boxing_fl; best=campaign/gpu/$a/checkpoints/best
    [ -f "$R/$a/config.toml" ] || [ -f "campaign/gpu/$a/config.toml" ] \
      || { echo "boxing-lowlr-ab resumes campaign/gpu/$a: carry that store"; exit 2; }
    RESUME_EXTRA="${RESUME_EXTRA:-} --set eval.every=${EVAL_EVERY:-60}" train transfer boxing $a "${TR_MIN:-8}" \
      --from "$(src pre_boxing)" > "$OUT/ta.txt" &
    train transfer boxing tr240_boxing_lowlr "${TR_MIN:-8}" --from "$(src pre_boxing)" --config "campaign/gpu/$a/config.toml" \
      --init-players "$best/player_red.pt" --init-players "$best/player_blue.pt" --set ppo.adaptive_lr=false \
      --set "ppo.lr=${LR:-2e-5}" --set "eval.every=${EVAL_EVERY:-60}" > "$OUT/tc.txt" &
    wait; cat "$OUT/ta.txt" "$OUT/tc.txt"; rm -f "$OUT/ta.txt" "$OUT/tc.txt" ;;
  boxing-lowlr-blue)  # two branches from the falls-lose arm's best players (checkpoints/best/, the shipped
    # boxers) at a constant small rate (LR, default 2e-5), side by side: C both seats learn; D only blue learns,
    # against the shipped red frozen (schedule.frozen_seat; the shipped blue never punches). The arm itself
    # went past its best (falls 94-100 % at 600-720).
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    a=tr240_boxing_fl; best=campaign/gpu/$a/checkpoints/best
    [ -f "$best/player_red.pt" ] || { echo "boxing-lowlr-blue starts from $best: carry the store campaign/gpu/$a"; exit 2; }
    common=(--from "$(src pre_boxing)" --config "campaign/gpu/$a/config.toml" --init-players "$best/player_red.pt"
      --init-players "$best/player_blue.pt" --set ppo.adaptive_lr=false --set "ppo.lr=${LR:-2e-5}" --set "eval.every=${EVAL_EVERY:-40}"
      --set "eval.bouts=${EVAL_BOUTS:-64}")  # on a GPU 64 bouts a pairing take about the time 16 do: a surer best
    train transfer boxing tr240_boxing_lowlr "${TR_MIN:-8}" "${common[@]}" > "$OUT/tc.txt" &
    train transfer boxing tr240_boxing_blue "${TR_MIN:-8}" "${common[@]}" --set schedule.frozen_seat=red > "$OUT/td.txt" &
    wait; cat "$OUT/tc.txt" "$OUT/td.txt"; rm -f "$OUT/tc.txt" "$OUT/td.txt" ;;
  boxing-br)  # alternating best responses from the blue branch (blue alone against the frozen red, constant 2e-5;
    # 174 iterations on an H100, then on a CPU at the GPU's batch: campaign/cpu/tr240_boxing_blue, whose best
    # blue, 180, shipped in session 30): D resumed at the GPU's shape, beside E, red alone against D's best blue
    # frozen (a fresh branch from D's checkpoints/best/, same rate and evaluation)
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    d=tr240_boxing_blue; store=campaign/cpu/$d; best=$store/checkpoints/best
    [ -f "$best/player_blue.pt" ] || { echo "boxing-br resumes $store (out of the tree: git archive efddfb4 $store | tar -x), carry it"; exit 2; }
    [ -f "$R/$d/config.toml" ] || cp -r "$store" "$R/$d"
    # the CPU store's shape back to the GPU's (a compact store resumes at other worlds)
    shape=${SHAPE:-"--worlds 4096 --set ppo.steps_per_env=24 --set sim.cpu_threads=0 --set eval.bouts=64 --set eval.every=40"}
    RESUME_EXTRA="${RESUME_EXTRA:-$shape}" train transfer boxing $d "${TR_MIN:-8}" > "$OUT/td.txt" &
    train transfer boxing tr240_boxing_red "${TR_MIN:-8}" --from "$store/decoder_source.pt" --config "$store/config.toml" \
      --init-players "$best/player_red.pt" --init-players "$best/player_blue.pt" --set schedule.frozen_seat=blue $shape > "$OUT/te.txt" &
    wait; cat "$OUT/td.txt" "$OUT/te.txt"; rm -f "$OUT/td.txt" "$OUT/te.txt" ;;
  boxing-mirror)  # a blue that punches: blue starts from the shipped red's weights (the red policy plays the blue
    # seat: red against itself lands damage in 78 % of bouts but falls in 94 %, session 33) and learns alone
    # against that red frozen, kept by its net wins; the falls-lose rewards and rate of tr240_boxing_blue's config.
    # Resumes the CPU lineage's store (campaign/cpu/tr240_boxing_mirror) at the GPU's shape where it is carried,
    # else starts from tr240_boxing_blue's best red (`git archive efddfb4 campaign/cpu/tr240_boxing_blue | tar -x`)
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    d=tr240_boxing_mirror; cpu=campaign/cpu/$d; store=campaign/cpu/tr240_boxing_blue; best=$store/checkpoints/best
    shape=${SHAPE:-"--worlds 4096 --set ppo.steps_per_env=24 --set sim.cpu_threads=0 --set eval.bouts=64 --set eval.every=${EVAL_EVERY:-50}"}
    if [ -f "$cpu/config.toml" ]; then
      [ -f "$R/$d/config.toml" ] || cp -r "$cpu" "$R/$d"
      RESUME_EXTRA="${RESUME_EXTRA:-$shape}" train transfer boxing $d "${TR_MIN:-9}"
    else
      [ -f "$best/player_red.pt" ] || { echo "boxing-mirror needs $cpu or $store: carry one"; exit 2; }
      train transfer boxing $d "${TR_MIN:-9}" --from "$store/decoder_source.pt" --config "$store/config.toml" \
        --init-players "$best/player_red.pt" --set schedule.frozen_seat=red $shape
    fi ;;
  fencing-br|fencing-br-pot)  # fencing-br-pot: the same with the potential close term and the authors' ±10
    # (session 32: with the dense close term both learners got worse at their own bouts). The boxers' best response for the fencers (boxing-lowlr-blue's D): from the shipped fencers (their
    # decoder: campaign/cpu/tr_fencing/decoder_source.pt), at a constant 2e-5 and the GPU's batch, side by side:
    # FB blue alone against the frozen shipped red, FR red alone against the frozen shipped blue. Kept by eval/score
    # (the share decided by a touch less falls and exits), 64 bouts a pairing from 4 m
    export KEYS=red/reward_mean,blue/reward_mean,eval/score
    store=campaign/cpu/tr_fencing
    [ -f "$store/decoder_source.pt" ] || { echo "fencing-br starts from $store: carry that store"; exit 2; }
    common=(--from "$store/decoder_source.pt" --config "$store/config.toml" --init-players assets/policies/fencing_red.pt
      --init-players assets/policies/fencing_blue.pt --set ppo.adaptive_lr=false --set "ppo.lr=${LR:-2e-5}"
      --set ppo.minibatch_size=8192 --set ppo.epochs=5 --set ppo.steps_per_env=24 --set sim.cpu_threads=0
      --set "eval.every=${EVAL_EVERY:-40}" --set "eval.bouts=${EVAL_BOUTS:-64}" --worlds "${WORLDS:-4096}")
    sfx=""; if [ "$1" = fencing-br-pot ]; then sfx=_pot
      common+=(--set fencing.close_shaping=potential --set fencing.w_close=1 --set fencing.match_scale=10); fi
    train transfer fencing tr240_fencing_blue$sfx "${TR_MIN:-8}" "${common[@]}" --set schedule.frozen_seat=red > "$OUT/tfb.txt" &
    train transfer fencing tr240_fencing_red$sfx "${TR_MIN:-8}" "${common[@]}" --set schedule.frozen_seat=blue > "$OUT/tfr.txt" &
    wait; cat "$OUT/tfb.txt" "$OUT/tfr.txt"; rm -f "$OUT/tfb.txt" "$OUT/tfr.txt" ;;
  transfer-one)  # one sport alone (SPORT, default boxing): a run alone gets ~2.4x the samples/s it gets in a pair
    sp=${SPORT:-boxing}; KEYS=red/reward_mean,blue/reward_mean train transfer "$sp" "tr_$sp" "${TR_MIN:-8}" \
      --from "$(src pre_$sp)" --config $TR --pool-size 4 ;;
  transfer-bouts)  # transfer-pair, then the bouts stage on its players
    bash "$0" transfer-pair; bash "$0" bouts ;;
  all-short)  # everything in one call when device time is short: pre-pair, transfer-pair, bouts
    bash "$0" pre-pair; bash "$0" transfer-bouts ;;
  solo-ratio)  # raw Newton vs training samples/s in one call: bench, then pre_boxing alone for SOLO_MIN
    timeout 150 $W bench --sport boxing --worlds 4096 --players 1 --json 2>&1 | tail -1 | tee "$OUT/bench_p1.jsonl"
    train pretrain boxing pre_boxing "${SOLO_MIN:-1}" --config $PRE ;;
  bouts)
    for s in boxing fencing; do
      bouts $s "$R/tr_$s/checkpoints/player_red.pt" "$R/tr_$s/checkpoints/player_blue.pt" 100 bouts_$s &
      bouts $s random random 100 bouts_${s}_random &
    done; wait
    tar -C "$OUT" -cf "$OUT/bouts.tar" $(cd "$OUT" && ls bouts_*) && (cd "$OUT" && rm -f bouts_*) ;;
  bench-settings)  # issue numbers in one call: raw/env steps at 4096/8192 per physics setting (SETTINGS="hz:it:ls ..."), then --train (NO_TRAIN=1: not)
    for st in ${SETTINGS:-240:100:50 240:10:5 480:100:50}; do IFS=: read -r hz it ls <<< "$st"
      timeout 200 $W bench --sport boxing --worlds 4096,8192 --json --set sim.physics_hz=$hz \
        --set sim.iterations=$it --set sim.ls_iterations=$ls 2>/dev/null | sed "s/^{/{\"setting\": \"$st\", /" | tee -a "$OUT/bench_settings.jsonl"
    done
    [ -n "${NO_TRAIN:-}" ] || timeout 300 $W bench --train --worlds 4096 --iterations 3 --json --profile "$OUT/profile.txt" \
      2>/dev/null | tee "$OUT/bench_train.jsonl" ;;
  bench-default)  # the issue's numbers at the default settings only, for a short device budget (~4 min)
    timeout 150 $W bench --sport boxing --worlds 4096,8192 --json 2>/dev/null | sed 's/^{/{"setting": "default", /' \
      | tee -a "$OUT/bench_settings.jsonl"
    timeout 200 $W bench --train --worlds 4096 --iterations 3 --json --profile "$OUT/profile.txt" 2>/dev/null \
      | tee "$OUT/bench_train.jsonl" ;;
  bench-compare)  # the issue's numbers within BUDGET_S seconds, most needed first: the graphed update checked,
    # raw/env steps at 4096/8192 (default settings), --train, the other settings' rows, the eager update beside it
    t0=$SECONDS; left() { echo $(( ${BUDGET_S:-560} - (SECONDS - t0) )); }
    timeout 90 python3 -m tests.test_cuda_graph > "$OUT/cuda_graph_test.txt" 2>&1; echo "cuda graph test rc $?"; tail -3 "$OUT/cuda_graph_test.txt"
    settings_row() {  # hz:iterations:ls_iterations
      IFS=: read -r hz it ls <<< "$1"
      timeout "$2" $W bench --sport boxing --worlds 4096,8192 --json --set sim.physics_hz=$hz --set sim.iterations=$it \
        --set sim.ls_iterations=$ls 2>/dev/null | sed "s/^{/{\"setting\": \"$1\", /" | tee -a "$OUT/bench_settings.jsonl"
    }
    settings_row 240:100:50 150
    timeout $(( $(left) < 220 ? $(left) : 220 )) $W bench --train --worlds 4096 --iterations 3 --json --profile "$OUT/profile.txt" \
      2>"$OUT/bench_train.err" | tee "$OUT/bench_train.jsonl"; tail -3 "$OUT/bench_train.err"
    for st in 240:10:5 480:100:50; do [ "$(left)" -gt 70 ] && settings_row $st $(( $(left) < 100 ? $(left) : 100 )); done
    [ "$(left)" -gt 150 ] && timeout $(left) $W bench --train --worlds 4096 --iterations 3 --json --profile "$OUT/profile_eager.txt" \
      --set ppo.cuda_graph=false --set ppo.tf32=false 2>/dev/null | sed 's/^{/{"update": "eager fp32", /' \
      | tee "$OUT/bench_train_eager.jsonl"
    echo "bench-compare took $(( SECONDS - t0 )) s" ;;
  graphs)  # the rollout's graphs (issue 17): checked (~200 s: the envs compile for the GPU), then --train with and without the env's graph, then 8192 rows
    t0=$SECONDS; left() { echo $(( ${BUDGET_S:-560} - (SECONDS - t0) )); }
    PYTHONPATH=$PYTHONPATH:. timeout 300 python3 -P -m tests.test_cuda_graph > "$OUT/cuda_graph_test.txt" 2>&1; echo "cuda graph test rc $?"; tail -5 "$OUT/cuda_graph_test.txt"
    timeout $(( $(left) < 220 ? $(left) : 220 )) $W bench --train --worlds 4096 --iterations 3 --json --profile "$OUT/profile.txt" \
      2>"$OUT/bench_train.err" | tee "$OUT/bench_train.jsonl"; tail -3 "$OUT/bench_train.err"
    [ "$(left)" -gt 150 ] && timeout $(( $(left) < 200 ? $(left) : 200 )) $W bench --train --worlds 4096 --iterations 3 --json \
      --set sim.graph=false 2>/dev/null | sed 's/^{/{"env_graph": false, /' | tee -a "$OUT/bench_train.jsonl"
    [ "$(left)" -gt 60 ] && timeout $(left) $W bench --sport boxing --worlds 8192 --json 2>/dev/null | tee "$OUT/bench_8192.jsonl"
    echo "graphs took $(( SECONDS - t0 )) s" ;;
  overlap)  # ppo.overlap_update (issue 17): its GPU test, bench --train without and with it, the raw step at rollout states, one call
    t0=$SECONDS; left() { echo $(( ${BUDGET_S:-560} - (SECONDS - t0) )); }
    PYTHONPATH=$PYTHONPATH:. timeout 120 python3 -P -m tests.test_cuda_graph --hang-s 60 test_the_overlapped_update_on_its_side_stream_matches_one_stream \
      > "$OUT/overlap_test.txt" 2>&1; echo "overlap test rc $?"; tail -3 "$OUT/overlap_test.txt"
    for ov in false true; do [ "$(left)" -gt 100 ] && timeout $(( $(left) < 220 ? $(left) : 220 )) $W bench --train \
      --worlds ${WORLDS:-4096} --iterations ${ITERS:-4} --json --set ppo.overlap_update=$ov 2>"$OUT/bench_overlap_$ov.err" \
      | sed "s/^{/{\"overlap_update\": $ov, /" | tee -a "$OUT/bench_train_overlap.jsonl"; done
    # the raw step at a rollout's states beside the at-rest one bench divides by (~60 s)
    [ "$(left)" -gt 80 ] && timeout $(left) python3 bench/raw_at_training_states.py ${WORLDS:-4096} 24 2>/dev/null \
      | tee "$OUT/raw_at_training_states.jsonl"
    echo "overlap took $(( SECONDS - t0 )) s" ;;
  solver)  # issue 17: MuJoCo-Warp's solver limits at a rollout's states, then pretraining samples/s under them, one call
    t0=$SECONDS; left() { echo $(( ${BUDGET_S:-560} - (SECONDS - t0) )); }
    for lim in ${LIMITS:-100/50 10/5 5/3}; do [ "$(left)" -gt 90 ] && timeout $(( $(left) < 150 ? $(left) : 150 )) \
      python3 bench/raw_at_training_states.py ${WORLDS:-4096} 24 --set sim.iterations=${lim%/*} --set sim.ls_iterations=${lim#*/} \
      2>>"$OUT/solver_limits.err" | tee -a "$OUT/solver_limits.jsonl"; done
    lim=${TRAIN_LIMITS:-10/5}
    for ov in false true; do [ "$(left)" -gt 90 ] && timeout $(( $(left) < 200 ? $(left) : 200 )) $W bench --train --stages pretrain \
      --worlds ${WORLDS:-4096} --iterations ${ITERS:-4} --json --set sim.iterations=${lim%/*} --set sim.ls_iterations=${lim#*/} \
      --set ppo.overlap_update=$ov 2>"$OUT/bench_solver_$ov.err" \
      | sed "s|^{|{\"overlap_update\": $ov, \"solver\": \"$lim\", |" | tee -a "$OUT/bench_train_solver.jsonl"; done
    echo "solver took $(( SECONDS - t0 )) s" ;;
  issue17)  # overlap, then solver (without its 100/50 row: overlap times that one) in what is left of one call
    t0=$SECONDS; total=${BUDGET_S:-560}
    BUDGET_S=$(( total * 3 / 5 )) bash "$0" overlap
    BUDGET_S=$(( total - (SECONDS - t0) )) LIMITS=${LIMITS:-"10/5 5/3"} bash "$0" solver ;;
  pretrain-both)
    train pretrain boxing pre_boxing "${PRE_MIN:-3}" --motion .data/boxing_cmu.npz --config $PRE
    train pretrain fencing pre_fencing "${PRE_MIN2:-2.5}" --config $PRE ;;
  *) echo "usage: $0 STAGE, one of: $(grep -oE "^  [a-z0-9|-]+\)" "$0" | tr -d " )" | paste -sd "|")"; exit 2 ;;
esac
