"""Training: SGD with Nesterov momentum, linear warm-up then cosine (or step) decay, checkpoints,
resume, a progress bar, a training log and a PNG of the loss curves.

    cd model && /usr/bin/python3 -m cranepick_model.train --config configs/default.yaml \
        --data ../build/datasets/train --out ../build/train/default [--iterations N] [--resume]

The run folder holds ``config.yaml`` (the merged config), ``checkpoint.pt`` (written every
``train.checkpoint_every`` iterations, atomically), ``train.log`` (text), ``losses.jsonl`` (one JSON
record per logged iteration), ``losses.png`` and, at the end, ``model.pt``. ``--resume`` continues
from ``checkpoint.pt``: the data order and augmentation of iteration i depend only on the seed and i,
so a resumed run sees the same samples as an uninterrupted one.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch

from . import config as config_mod, data
from .progress import Progress
from .datasets import OcidGraspDataset
from .network import build_network


def learning_rate(cfg_train: dict, iteration: int) -> float:
    """Learning rate at ``iteration`` (0-based): linear warm-up from ``lr * warmup_factor`` over
    ``warmup_iters``, then cosine to 0 at ``iterations`` (or x0.1 at 2/3 and 8/9 for ``step``)."""
    base, total, warm = cfg_train["lr"], cfg_train["iterations"], cfg_train["warmup_iters"]
    if iteration < warm:
        alpha = iteration / warm
        factor = cfg_train["warmup_factor"] * (1 - alpha) + alpha
    else:
        factor = 1.0
    if cfg_train["schedule"] == "cosine":
        progress = min(max(iteration - warm, 0) / max(total - warm, 1), 1.0)
        decay = 0.5 * (1 + math.cos(math.pi * progress))
    elif cfg_train["schedule"] == "step":
        decay = 0.1 ** sum(iteration >= total * f for f in (2 / 3, 8 / 9))
    else:
        decay = 1.0
    return base * factor * decay


def batch_indices(num_items: int, batch_size: int, seed: int, iteration: int) -> list[int]:
    """Item indices of one batch: epochs are seeded permutations, consumed batch by batch."""
    per_epoch = max(num_items // batch_size, 1)
    epoch, step = divmod(iteration, per_epoch)
    perm = np.random.default_rng([seed, epoch]).permutation(num_items)
    if num_items < batch_size:
        perm = np.resize(perm, batch_size)
    return [int(i) for i in perm[step * batch_size:(step + 1) * batch_size]]


def make_optimizer(net, cfg_train: dict) -> torch.optim.Optimizer:
    decay, no_decay = [], []
    for name, p in net.named_parameters():
        if p.requires_grad:
            (no_decay if p.ndim == 1 else decay).append(p)
    return torch.optim.SGD([{"params": decay, "weight_decay": cfg_train["weight_decay"]},
                            {"params": no_decay, "weight_decay": 0.0}],
                           lr=cfg_train["lr"], momentum=cfg_train["momentum"],
                           nesterov=cfg_train["nesterov"] and cfg_train["momentum"] > 0)


def plot_losses(records: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not records:
        return
    keys = [k for k in records[0] if k not in ("iteration", "lr", "seconds", "images_per_s")]
    it = [r["iteration"] for r in records]
    fig, ax = plt.subplots(figsize=(8, 5))
    for k in keys:
        ax.plot(it, [r[k] for r in records], label=k, linewidth=1.2 if k == "total" else 0.8)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


def load_expanding(net, state: dict, fresh: tuple = ()) -> None:
    """Loads ``state`` into ``net`` where a tensor may have more input channels (dim 1) in ``net``
    than in ``state`` (e.g. the instance head's 1x1 reduction when axis maps are added): the saved
    weights fill the leading channels and the new ones start at zero, so the network computes what it
    computed before until training teaches it the new inputs. The network parts named in ``fresh``
    (config.NETWORK_PARTS) keep their new initialisation and take nothing from ``state`` (a head
    trained anew on a trained trunk, e.g. for another CoordConv variant). Any other mismatch raises
    RuntimeError."""
    unknown = [part for part in fresh if part not in config_mod.NETWORK_PARTS]
    if unknown:
        raise ValueError(f"fresh parts {unknown} are not network parts ({', '.join(config_mod.NETWORK_PARTS)})")
    own = net.state_dict()
    merged = {key: value for key, value in own.items() if key.split(".", 1)[0] in fresh}
    for key, value in state.items():
        if key.split(".", 1)[0] in fresh:
            continue
        target = own.get(key)
        if (target is not None and target.shape != value.shape and target.ndim == value.ndim >= 2
                and target.shape[0] == value.shape[0] and target.shape[2:] == value.shape[2:]
                and target.shape[1] > value.shape[1]):
            grown = torch.zeros_like(target)
            grown[:, : value.shape[1]] = value
            merged[key] = grown
        else:
            merged[key] = value
    # checked before loading: torch's load_state_dict copies the tensors that fit before it raises
    # for the ones that do not, which would leave the network half loaded
    wrong = [f"{k}: saved {tuple(v.shape)}, network {tuple(own[k].shape)}"
             for k, v in merged.items() if k in own and v.shape != own[k].shape]
    missing = sorted(set(own) - set(merged))
    unexpected = sorted(set(merged) - set(own))
    if wrong or missing or unexpected:
        raise RuntimeError("weights do not fit this network: "
                           + "; ".join(wrong[:3] + [f"missing {k}" for k in missing[:3]]
                                       + [f"unexpected {k}" for k in unexpected[:3]]))
    net.load_state_dict(merged)


def frozen_parts(net, trainable: list) -> list:
    """Stops the gradient of every network part not named in ``trainable`` (["all"]: none frozen);
    returns the frozen modules."""
    if "all" in trainable:
        return []
    frozen = [getattr(net, name) for name in config_mod.NETWORK_PARTS if name not in trainable]
    for module in frozen:
        module.requires_grad_(False)
    return frozen


class Trainer:
    """Trains a network on a sequence of dataset items (any object with ``len`` and ``[]``)."""

    def __init__(self, cfg: dict, dataset, out_dir: str | None = None, *, progress: bool = True, log=None):
        self.cfg = cfg
        self.dataset = dataset
        self.out_dir = out_dir
        self.progress = progress
        self.log_stream = log
        torch.manual_seed(cfg["seed"])
        self.net = build_network(cfg)
        self.frozen = frozen_parts(self.net, cfg["train"]["trainable"])
        self.optimizer = make_optimizer(self.net, cfg["train"])
        self.iteration = 0
        self.seconds = 0.0
        self.records: list[dict] = []
        if out_dir:
            os.makedirs(out_dir, exist_ok=True)

    # -- persistence ------------------------------------------------------------------------
    def checkpoint_path(self) -> str:
        return os.path.join(self.out_dir, "checkpoint.pt")

    def save_checkpoint(self) -> None:
        state = {"config": self.cfg, "model": self.net.state_dict(), "optimizer": self.optimizer.state_dict(),
                 "iteration": self.iteration, "seconds": self.seconds, "records": self.records}
        tmp = self.checkpoint_path() + ".tmp"
        torch.save(state, tmp)
        os.replace(tmp, self.checkpoint_path())
        plot_losses(self.records, os.path.join(self.out_dir, "losses.png"))

    def resume(self) -> bool:
        path = self.checkpoint_path()
        if not os.path.isfile(path):
            return False
        state = torch.load(path, map_location="cpu")
        self.net.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.iteration = state["iteration"]
        self.seconds = state["seconds"]
        self.records = state["records"]
        # the log may run ahead of the checkpoint: keep it consistent with the state resumed from
        with open(os.path.join(self.out_dir, "losses.jsonl"), "w", encoding="utf-8") as f:
            f.writelines(json.dumps(r) + "\n" for r in self.records)
        return True

    def _log(self, text: str) -> None:
        if self.out_dir:
            with open(os.path.join(self.out_dir, "train.log"), "a", encoding="utf-8") as f:
                f.write(text + "\n")
        if self.log_stream:
            print(text, file=self.log_stream, flush=True)

    # -- the loop ---------------------------------------------------------------------------
    def step(self) -> dict:
        tr = self.cfg["train"]
        idx = batch_indices(len(self.dataset), tr["batch_size"], self.cfg["seed"], self.iteration)
        rng = np.random.default_rng([self.cfg["seed"], self.iteration, 7])
        torch.manual_seed(self.cfg["seed"] * 1_000_003 + self.iteration)  # RoI/anchor sampling
        batch = data.collate([data.prepare(self.dataset[i], self.cfg, rng) for i in idx])
        lr = learning_rate(tr, self.iteration)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.net.train()
        for part in self.frozen:
            part.eval()  # frozen parts keep their batch-norm statistics too
        losses = self.net.losses(batch)
        self.optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        if tr["grad_clip"] > 0:
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), tr["grad_clip"])
        self.optimizer.step()
        self.iteration += 1
        return {k: float(v.detach()) for k, v in losses.items()} | {"lr": lr}

    def run(self, iterations: int | None = None) -> list[dict]:
        tr = self.cfg["train"]
        end = iterations if iterations is not None else tr["iterations"]
        bar = Progress(end, label="train", unit="it", initial=self.iteration) if self.progress else None
        window: list[dict] = []
        window_start = time.time()
        while self.iteration < end:
            t0 = time.time()
            values = self.step()
            self.seconds += time.time() - t0
            if not all(math.isfinite(v) for v in values.values()):
                raise FloatingPointError(f"non-finite loss at iteration {self.iteration}: {values}")
            window.append(values)
            if self.iteration % tr["log_every"] == 0 or self.iteration == end:
                elapsed = time.time() - window_start
                record = {"iteration": self.iteration} | {k: float(np.mean([w[k] for w in window])) for k in window[0]}
                record["seconds"] = round(self.seconds, 1)
                record["images_per_s"] = len(window) * tr["batch_size"] / max(elapsed, 1e-9)
                self.records.append(record)
                if self.out_dir:
                    with open(os.path.join(self.out_dir, "losses.jsonl"), "a", encoding="utf-8") as f:
                        f.write(json.dumps(record) + "\n")
                self._log(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in record.items()))
                postfix = {"loss": f"{record['total']:.3f}", "ips": f"{record['images_per_s']:.2f}"}
                window, window_start = [], time.time()
            else:
                postfix = {}
            if bar:
                bar.update(1, **postfix)
            if self.out_dir and (self.iteration % tr["checkpoint_every"] == 0 or self.iteration == end):
                self.save_checkpoint()
        if bar:
            bar.close()
        return self.records

    def save_model(self, path: str, extra: dict | None = None) -> None:
        state = {"config": self.cfg, "model": self.net.state_dict(),
                 "training": {"iterations": self.iteration, "seconds": round(self.seconds, 1),
                              "batch_size": self.cfg["train"]["batch_size"],
                              "images_per_s": round(self.iteration * self.cfg["train"]["batch_size"] / max(self.seconds, 1e-9), 3)}}
        if extra:
            state["training"].update(extra)
        torch.save(state, path)


def open_dataset(root: str, split: str):
    """A split of a dataset in the OCID_grasp layout (the real dataset and crane-sim's), read by
    :class:`datasets.OcidGraspDataset`; malformed files raise :class:`datasets.DatasetFormatError`."""
    return OcidGraspDataset(root, split=split)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cranepick_model.train", description=__doc__.split("\n")[0])
    parser.add_argument("--config", default="configs/default.yaml", help="YAML config (default: configs/default.yaml)")
    parser.add_argument("--data", help="dataset folder (OCID_grasp layout); overrides train.data")
    parser.add_argument("--split", help="split name; overrides train.split")
    parser.add_argument("--out", required=True, help="run folder for checkpoints, log and plot")
    parser.add_argument("--iterations", type=int, help="overrides train.iterations")
    parser.add_argument("--stop-at", type=int, metavar="N",
                        help="stop after iteration N and write model.pt (the schedule still spans train.iterations)")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt if present")
    parser.add_argument("--init-from", metavar="CHECKPOINT",
                        help="start from these network weights (a checkpoint.pt or model.pt whose tensors have "
                             "this config's shapes) with a fresh optimiser and schedule: fine-tuning")
    parser.add_argument("--fresh", action="append", default=[], choices=config_mod.NETWORK_PARTS, metavar="PART",
                        help="with --init-from: this network part keeps its fresh initialisation (repeatable; "
                             "e.g. instance_head to train a head of another CoordConv variant on a trained trunk)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.fresh and not args.init_from:
        print("train: --fresh needs --init-from (without it every part starts fresh)", file=sys.stderr)
        return 2
    try:
        cfg = config_mod.load(args.config)
        if args.data:
            cfg["train"]["data"] = args.data
        if args.split:
            cfg["train"]["split"] = args.split
        if args.iterations is not None:
            cfg["train"]["iterations"] = args.iterations
        config_mod.validate(cfg, args.config)
    except config_mod.ConfigError as e:
        print(f"train: {e}", file=sys.stderr)
        return 2
    if not cfg["train"]["data"]:
        print("train: no dataset: give --data DIR or train.data in the config", file=sys.stderr)
        return 2
    torch.set_num_threads(cfg["train"]["threads"])
    try:
        dataset = open_dataset(cfg["train"]["data"], cfg["train"]["split"])
    except Exception as e:  # the reader's DatasetFormatError or OSError, reported the same way
        print(f"train: cannot open dataset {cfg['train']['data']!r} split {cfg['train']['split']!r}: {e}", file=sys.stderr)
        return 2
    if len(dataset) == 0:
        print(f"train: dataset {cfg['train']['data']!r} split {cfg['train']['split']!r} is empty", file=sys.stderr)
        return 2
    trainer = Trainer(cfg, dataset, args.out, progress=not args.no_progress)
    if args.resume and trainer.resume():
        saved = config_mod.from_dict(torch.load(trainer.checkpoint_path(), map_location="cpu")["config"])
        if {k: v for k, v in saved.items() if k != "train"} != {k: v for k, v in cfg.items() if k != "train"}:
            print("train: --resume: the checkpoint's network config differs from --config", file=sys.stderr)
            return 2
        trainer._log(f"resumed at iteration {trainer.iteration}")
    elif args.init_from:
        try:
            state = torch.load(args.init_from, map_location="cpu")
            load_expanding(trainer.net, state["model"] if "model" in state else state, tuple(args.fresh))
        except (OSError, RuntimeError, KeyError) as e:
            print(f"train: --init-from {args.init_from!r}: cannot load its weights into this config: {e}",
                  file=sys.stderr)
            return 2
        trainer._log(f"start: {len(dataset)} items from {cfg['train']['data']} split {cfg['train']['split']}, "
                     f"weights from {args.init_from}"
                     + (f" except {', '.join(args.fresh)} (fresh)" if args.fresh else ""))
    else:
        trainer._log(f"start: {len(dataset)} items from {cfg['train']['data']} split {cfg['train']['split']}")
    config_mod.dump(cfg, os.path.join(args.out, "config.yaml"))
    if args.stop_at is not None and not 0 < args.stop_at <= cfg["train"]["iterations"]:
        print(f"train: --stop-at {args.stop_at}: must be in 1..train.iterations ({cfg['train']['iterations']})",
              file=sys.stderr)
        return 2
    trainer.run(args.stop_at)
    command = "python3 -m cranepick_model.train " + " ".join(argv if argv is not None else sys.argv[1:])
    trainer.save_model(os.path.join(args.out, "model.pt"),
                       {"command": command, "train_data": os.path.abspath(cfg["train"]["data"]),
                        "train_scenes": len(dataset)})
    trainer._log(f"done: iterations={trainer.iteration} seconds={trainer.seconds:.0f} "
                 f"images_per_s={trainer.iteration * cfg['train']['batch_size'] / max(trainer.seconds, 1e-9):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
