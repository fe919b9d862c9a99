#!/usr/bin/env bash
# Waits for the default training run to finish, then exports it to model/weights/default and
# evaluates it on the held-out scenes (through OpenCV DNN, the runtime's path).
#
#   model/scripts/finish_default.sh [RUN_DIR] [HELDOUT_DIR]
#
# Defaults: build/train/default and build/datasets/heldout. Writes RUN_DIR/eval.txt (ends with the
# 'eval: images=N grasp_acc=A inst_iou=I fgbg_iou=F' line);
# commits nothing (review and `git add model/weights/default` by hand).
set -euo pipefail
top=$(cd "$(dirname "$0")/../.." && pwd)
run=$(realpath -m "${1:-$top/build/train/default}")
heldout=$(realpath -m "${2:-$top/build/datasets/heldout}")
cd "$top/model"
while [ ! -f "$run/model.pt" ]; do
  if ! pgrep -f "cranepick_model.train .*--out $(basename "$run")" >/dev/null 2>&1 \
     && ! pgrep -f "cranepick_model.train .*--out .*$(basename "$run")" >/dev/null 2>&1; then
    echo "finish_default: no model.pt in $run and no training process: resume the run first" >&2
    exit 1
  fi
  sleep 60
done
/usr/bin/python3 -m cranepick_model.export --checkpoint "$run/model.pt" --name default --out weights \
  --eval-data "$heldout" --eval-split validation_0 --card-notes scripts/default_card_notes.md --allow-relative-parity | tee "$run/eval.txt"
du -sh weights/default | tee -a "$run/eval.txt"
