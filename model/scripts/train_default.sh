#!/usr/bin/env bash
# Trains the shipped default model in its five stages (docs/model.md "Training the default model"),
# then exports it to model/weights/default and evaluates it on the held-out scenes.
#
#   model/scripts/train_default.sh [TRAIN_DATA] [HELDOUT_DATA]
#
# Defaults: build/datasets/train (crane-sim dataset --seed 101 --scenes 1250) and build/datasets/heldout
# (--seed 202). Every stage resumes from its own checkpoint when interrupted, and a finished stage
# (its model.pt exists) is skipped, so running the script again continues where it stopped.
# Run folders: build/train/default (stage 1), default-ft (stage 2), default-head (stage 3),
# default-head4 (stage 4), default-head5 (stage 5).
set -euo pipefail
top=$(cd "$(dirname "$0")/../.." && pwd)
data=$(realpath -m "${1:-$top/build/datasets/train}")
heldout=$(realpath -m "${2:-$top/build/datasets/heldout}")
runs=$top/build/train
cd "$top/model"
export OMP_WAIT_POLICY=PASSIVE

# stage NAME CONFIG [extra train arguments...]: trains one stage unless its model.pt exists.
stage() {
  local out=$runs/$1 config=$2
  shift 2
  if [ -f "$out/model.pt" ]; then
    echo "train_default: $out/model.pt exists, stage skipped"
    return
  fi
  if [ -f "$out/checkpoint.pt" ]; then
    /usr/bin/python3 -m cranepick_model.train --config "$config" --data "$data" --out "$out" --resume --no-progress "$@"
  else
    /usr/bin/python3 -m cranepick_model.train --config "$config" --data "$data" --out "$out" --no-progress "$@"
  fi
}

stage default configs/default-stage1.yaml --stop-at 1330
stage default-ft configs/default-stage2.yaml --init-from "$runs/default/model.pt"
stage default-head configs/default.yaml --init-from "$runs/default-ft/model.pt"
stage default-head4 configs/default-stage4.yaml --init-from "$runs/default-head/model.pt"
stage default-head5 configs/default-stage5.yaml --init-from "$runs/default-head4/model.pt"
/usr/bin/python3 -m cranepick_model.export --checkpoint "$runs/default-head5/model.pt" --name default --out weights \
  --eval-data "$heldout" --eval-split validation_0 --card-notes scripts/default_card_notes.md | tee "$runs/default-head5/eval.txt"
du -sh weights/default | tee -a "$runs/default-head5/eval.txt"
