"""The paper's CoordConv ablation (Table 1 and the supplement's Table 1), reproduced on crane-sim logs.

    cd model && /usr/bin/python3 -m cranepick_model.ablation --config configs/ablation.yaml \
        --init-from weights/default/model.pt --data TRAIN --heldout HELDOUT --out RUNS/ablation

For every variant (coordconv.CHANNELS order, or ``--variants``) the instance head is trained anew
(``train --init-from INIT --fresh instance_head``) on the same trunk (frozen where the config's
``train.trainable`` says so, as configs/ablation.yaml does), with the same config
apart from ``instance.coordconv``, the same data, iterations and seed; then evaluated with the same
PyTorch pipeline on the same held-out images. Everything else of the network (trunk, grasp and
semantic heads) is the trunk of INIT, so the grasp and fg/bg figures are the same for every row:
the ablation measures the instance masks alone, as the paper's tables do.

Resumable: a variant whose ``eval.json`` exists is not run again, one whose ``checkpoint.pt`` exists
resumes. ``OUT/ablation.md`` (the table) and ``OUT/ablation.json`` are rewritten after every variant.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from . import config as config_mod, coordconv

# What each variant feeds the head besides the features (coordconv.py's channel order).
MAPS = {
    "none": "-",
    "rel": "X_rel, Y_rel",
    "rel+ddist": "X_rel, Y_rel, D_dist",
    "rel+ddist+f25d": "X_rel, Y_rel, D_dist, F_2.5D (full DACC)",
    "rel+dsim": "X_rel, Y_rel, D_sim",
    "rel+hha": "X_rel, Y_rel, H_dist (3)",
}

# The paper's instance IoU on Siléane for the variants it reports (Table 1; supplement Table 1),
# percent. The paper's D_sim and HHA rows also carry F_2.5D over X_rel, Y_rel only; ours do not.
PAPER_SILEANE = {"none": 83.01, "rel": 85.63, "rel+ddist+f25d": 91.27, "rel+dsim": 90.91, "rel+hha": 89.68}


def run_name(variant: str) -> str:
    return variant.replace("+", "-")


def variant_config(base: dict, variant: str) -> dict:
    """``base`` with ``instance.coordconv`` set to ``variant``, validated."""
    if variant not in coordconv.CHANNELS:
        raise config_mod.ConfigError(f"unknown CoordConv variant '{variant}' (known: {', '.join(coordconv.CHANNELS)})")
    cfg = config_mod.from_dict({**base, "name": f"{base['name']}-{run_name(variant)}",
                                "instance": {**base["instance"], "coordconv": variant}})
    config_mod.validate(cfg, f"ablation variant {variant}")
    return cfg


def _python(module: str, args: list[str], log_path: str) -> None:
    """Runs ``python3 -m cranepick_model.MODULE ARGS`` in its own process (its own torch threads and
    memory), appending its output to ``log_path``; raises RuntimeError naming the command on failure."""
    command = [sys.executable, "-m", f"cranepick_model.{module}", *args]
    with open(log_path, "a", encoding="utf-8") as log:
        log.write("$ " + " ".join(command) + "\n")
        log.flush()
        done = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT, cwd=os.path.dirname(os.path.dirname(__file__)))
    if done.returncode != 0:
        raise RuntimeError(f"ablation: {' '.join(command)} failed (exit {done.returncode}); see {log_path}")


def run_variant(base: dict, variant: str, args) -> dict:
    """Trains (or resumes) and evaluates one variant; returns its row."""
    out = os.path.join(args.out, run_name(variant))
    os.makedirs(out, exist_ok=True)
    eval_path = os.path.join(out, "eval.json")
    log_path = os.path.join(out, "ablation.log")
    if not os.path.isfile(eval_path):
        cfg = variant_config(base, variant)
        config_path = os.path.join(out, "config-in.yaml")
        config_mod.dump(cfg, config_path)
        if not os.path.isfile(os.path.join(out, "model.pt")):
            train_args = ["--config", config_path, "--data", args.data, "--out", out, "--no-progress"]
            if os.path.isfile(os.path.join(out, "checkpoint.pt")):
                train_args.append("--resume")
            else:
                train_args += ["--init-from", args.init_from, "--fresh", "instance_head"]
            _python("train", train_args, log_path)
        eval_args = ["--weights", os.path.join(out, "model.pt"), "--engine", "torch", "--data", args.heldout,
                     "--split", args.split, "--json", eval_path + ".tmp", "--no-progress"]
        if args.limit:
            eval_args += ["--limit", str(args.limit)]
        _python("evaluate", eval_args, log_path)
        os.replace(eval_path + ".tmp", eval_path)
    with open(eval_path, encoding="utf-8") as f:
        summary = json.load(f)
    import torch

    training = torch.load(os.path.join(out, "model.pt"), map_location="cpu").get("training", {})
    return {"variant": variant, "channels": coordconv.num_channels(variant), "maps": MAPS[variant],
            "inst_iou": summary["inst_iou"], "grasp_acc": summary["grasp_acc"], "fgbg_iou": summary["fgbg_iou"],
            "images": summary["images"], "detected_objects": summary["detected_objects"],
            "iterations": training.get("iterations"), "train_seconds": training.get("seconds"),
            "paper_sileane": PAPER_SILEANE.get(variant)}


def format_table(rows: list[dict], command: str) -> str:
    lines = ["| CoordConv variant | maps | inst mIoU | grasp acc | fg/bg IoU | iterations | train s | paper, Siléane (%) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        paper = f"{r['paper_sileane']:.2f}" if r["paper_sileane"] is not None else "–"
        lines.append(f"| `{r['variant']}` | {r['maps']} | {r['inst_iou']:.4f} | {r['grasp_acc']:.4f} | "
                     f"{r['fgbg_iou']:.4f} | {r['iterations']} | {r['train_seconds']:.0f} | {paper} |")
    images = sorted({r["images"] for r in rows})
    lines.append("")
    lines.append(f"Held-out images: {', '.join(map(str, images))}. Command: `{command}`")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.ablation", description=__doc__.split("\n")[0])
    parser.add_argument("--config", default="configs/ablation.yaml", help="base config (default: configs/ablation.yaml)")
    parser.add_argument("--init-from", required=True, help="model.pt whose trunk every variant's head trains on")
    parser.add_argument("--data", required=True, help="training dataset folder (OCID_grasp layout)")
    parser.add_argument("--heldout", required=True, help="held-out dataset folder")
    parser.add_argument("--split", default="validation_0", help="held-out split (default: validation_0)")
    parser.add_argument("--limit", type=int, default=200, help="held-out images (default: 200; 0 = all)")
    parser.add_argument("--out", required=True, help="folder for one run per variant and the table")
    parser.add_argument("--variants", nargs="+", default=list(coordconv.CHANNELS), metavar="VARIANT",
                        help=f"default: all ({', '.join(coordconv.CHANNELS)})")
    args = parser.parse_args(argv)
    try:
        base = config_mod.load(args.config)
        for variant in args.variants:
            variant_config(base, variant)
    except config_mod.ConfigError as e:
        print(f"ablation: {e}", file=sys.stderr)
        return 2
    for path, what in ((args.init_from, "--init-from"), (args.data, "--data"), (args.heldout, "--heldout")):
        if not os.path.exists(path):
            print(f"ablation: {what} {path}: no such file or folder", file=sys.stderr)
            return 2
    args.init_from, args.data, args.heldout, args.out = (os.path.abspath(p) for p in
                                                         (args.init_from, args.data, args.heldout, args.out))
    os.makedirs(args.out, exist_ok=True)
    command = "python3 -m cranepick_model.ablation " + " ".join(argv if argv is not None else sys.argv[1:])
    rows = []
    for variant in args.variants:
        t0 = time.time()
        try:
            rows.append(run_variant(base, variant, args))
        except RuntimeError as e:
            print(e, file=sys.stderr)
            return 1
        print(f"ablation: {variant}: inst_iou={rows[-1]['inst_iou']:.4f} ({time.time() - t0:.0f} s)", flush=True)
        table = format_table(rows, command)
        with open(os.path.join(args.out, "ablation.md.tmp"), "w", encoding="utf-8") as f:
            f.write(table)
        os.replace(os.path.join(args.out, "ablation.md.tmp"), os.path.join(args.out, "ablation.md"))
        with open(os.path.join(args.out, "ablation.json"), "w", encoding="utf-8") as f:
            json.dump({"command": command, "rows": rows}, f, indent=1)
    print(format_table(rows, command), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
