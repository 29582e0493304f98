"""Peg stage from the ``tool`` camera only: two image-only learners trained on DART data.

Policy input: the last two ``tool`` frames (the camera rides the Z carriage: the peg is fixed in the
image and the plate / hole move). No state goes into the policy. Training uses the store's clean
``expert_action`` labels (``datagen run --noise 0.1`` puts recovery states into the data) and, as an
auxiliary *training-only* target, the stored hole-minus-stage offset and stage height (the network
must predict them from the images; they are never an input, and ``act`` never sees them).

``--model profile`` (50/50 on unseen seeds, see README.md): a fixed, not learned, image
transform -- row and column sums of a soft "yellow" mask (the hole plate is the only yellow thing
in view) -- then an MLP 448 -> 256 x 3 -> per-axis logits + aux. Task-specific: it relies on the
plate's colour (it would not survive ``--randomize color``).

``--model cnn`` (default; 50/50 with 50 demos, 48/50 with 150): 4 convolutions (5x5/2, 3x3/2, 3x3, 3x3;
optional BatchNorm) + ReLU in bfloat16 autocast -> 1x1 keypoint maps -> spatial soft-argmax (sub-pixel x, y per
map) and global average pooling -> MLP -> per-axis logits and the 3 auxiliary regressions. Augmentation: random
shift (+-``--shift`` px, the same for both frames; the peg and the plate move together, so the
peg-hole geometry survives) and colour jitter.

Both: per-axis cross entropy with inverse-sqrt-frequency class weights (the labels are mostly
"descend" and x / y "stay") + smooth-L1 on the auxiliary targets; every 10th episode held out,
per-axis accuracy (all frames and x / y / z "move" frames) printed during training.

Train (prints dataset size and training time), then evaluate::

    python -m bench.learners.peg_stage_tool_cnn train --model profile --data data/peg_tool_dart.zarr \
        --out /tmp/p.pt --steps 3000 --batch 256 --lr 1e-3
    datagen eval --task peg_stage --policy bench.learners.peg_stage_tool_cnn:load \
        --policy-arg checkpoint=/tmp/p.pt --obs-type pixels --cameras tool --image-size 96x128 \
        --n 50 --workers 2 --json

``--threads 1`` is the default: on this loaded 2-core machine two torch threads stalled every
step (an MLP step took 1.0 s wall with 2 threads, 0.036 s with 1).
"""

from __future__ import annotations

import argparse
import time
from collections import deque
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

STEP_M = 0.0015
#: Convolutions in bfloat16 only where the CPU computes it natively (AMX, AVX512-BF16: ~2.5x faster
#: than float32); on one without (an AVX2 EPYC) bfloat16 is ~10x slower: 0.82 vs 0.086 s for a batch
#: of 32 at 120x160 through the Lite6 image encoder, one thread.
BF16 = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
AUX_SCALE = np.array([10.0, 10.0, 10.0], dtype=np.float32)  # aux targets in lattice steps / 10


# --------------------------------------------------------------------------- model
def conv_bn(cin: int, cout: int, k: int, stride: int, norm: bool) -> nn.Sequential:
    """Conv + (BatchNorm) + ReLU. BatchNorm doubles the CPU cost here, so it is off by default."""
    if not norm:
        return nn.Sequential(nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2), nn.ReLU(inplace=True))
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class ToolNet(nn.Module):
    def __init__(self, history: int = 2, height: int = 96, width: int = 128, c: int = 32,
                 keypoints: int = 32, hidden: int = 256, norm: bool = False) -> None:
        super().__init__()
        self.features = nn.Sequential(
            conv_bn(3 * history, c // 2, 5, 2, norm),   # 1/2
            conv_bn(c // 2, c, 3, 2, norm),             # 1/4
            conv_bn(c, c, 3, 1, norm),
            conv_bn(c, c, 3, 1, norm),
        )
        self.keypoint_maps = nn.Conv2d(c, keypoints, 1)
        h, w = (height + 3) // 4, (width + 3) // 4
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], 1))
        self.log_temp = nn.Parameter(torch.zeros(()))
        dim = 2 * keypoints + c
        self.head = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(inplace=True),
                                  nn.Linear(hidden, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 9 + 3))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (B, 3h, H, W) float in [0, 1] -> per-axis logits (B, 3, 3), aux (B, 3)."""
        out = self.head(keypoint_features(self, x))
        return out[:, :9].reshape(-1, 3, 3), out[:, 9:]


def keypoint_features(net: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``net.features`` (the conv stack) and ``net.keypoint_maps`` on ``x`` in [0, 1] -> spatial soft-argmax
    keypoints (x, y per map over ``net.grid``, temperature ``net.log_temp``) and the mean-pooled channels."""
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=BF16):
        f = net.features((x * 2.0 - 1.0).contiguous(memory_format=torch.channels_last))
        maps = net.keypoint_maps(f)
    maps, f = maps.float(), f.float()
    b, k, h, w = maps.shape
    attn = torch.softmax(maps.reshape(b, k, h * w) / net.log_temp.exp(), dim=-1)
    return torch.cat([(attn @ net.grid).reshape(b, 2 * k), f.mean(dim=(2, 3))], 1)


def plate_profiles(frames: np.ndarray) -> np.ndarray:
    """(..., H, W, 3) uint8 -> (..., H + W) float32: row and column sums of a soft "yellow" mask.

    A fixed (not learned) image transform for the ``--model profile`` variant: the hole plate is
    the only yellow thing in the ``tool`` view, and the row / column projections of a soft mask keep
    the anti-aliased edges' sub-pixel position (the peg is fixed in this view, so the plate's
    position in the image is the peg-hole offset; its size is the height)."""
    f = frames.astype(np.int16)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    yellow = np.clip((np.minimum(r - b, 2 * (g - b)) - 30) / 40.0, 0.0, 1.0).astype(np.float32)
    return np.concatenate([yellow.sum(-1) / 32.0, yellow.sum(-2) / 32.0], -1)


class ProfileNet(nn.Module):
    """MLP on the stacked plate profiles of the last ``history`` frames."""

    def __init__(self, history: int, height: int, width: int, hidden: int = 256) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(history * (height + width), hidden), nn.ReLU(inplace=True),
                                 nn.Linear(hidden, hidden), nn.ReLU(inplace=True),
                                 nn.Linear(hidden, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 12))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(x.flatten(1))
        return out[:, :9].reshape(-1, 3, 3), out[:, 9:]


# --------------------------------------------------------------------------- data
def load_store(path: str, camera: str, max_episodes: int | None = None) -> dict:
    from datagen.store import EpisodeStore

    store = EpisodeStore.open(Path(path))
    n_ep = store.n_episodes if max_episodes is None else min(max_episodes, store.n_episodes)
    n = int(store.episode_ends[n_ep - 1])
    keys = store.data_keys()
    label_key = "expert_action" if "expert_action" in keys else "action"
    images = np.asarray(store.array(f"observation.images.{camera}")[:n])
    labels = np.asarray(store.array(label_key)[:n]).astype(np.int64)
    stage = np.asarray(store.array("observation.state")[:n], dtype=np.float32)
    hole = np.asarray(store.array("observation.environment_state")[:n], dtype=np.float32)
    aux = np.concatenate([(hole[:, :2] - stage[:, :2]), stage[:, 2:3] - hole[:, 2:3]], 1) / STEP_M / AUX_SCALE
    ends = np.asarray(store.episode_ends[:n_ep], dtype=np.int64)
    starts = np.concatenate([[0], ends[:-1]])
    ep_index = np.repeat(np.arange(n_ep), ends - starts)
    ep_start = np.repeat(starts, ends - starts)
    return {"images": images, "labels": labels, "aux": aux.astype(np.float32), "ep_index": ep_index,
            "ep_start": ep_start, "n_episodes": n_ep, "n_frames": n}


def batch_tensor(images: np.ndarray, rows: np.ndarray, ep_start: np.ndarray, history: int) -> torch.Tensor:
    """Rows -> (B, 3h, H, W) float [0, 1] of frames t-h+1..t (the episode's first frame repeated)."""
    hrows = np.maximum(rows[:, None] + np.arange(-history + 1, 1)[None], ep_start[rows][:, None])
    fr = torch.from_numpy(images[hrows])  # (B, h, H, W, 3) uint8
    b, h, hh, ww, _ = fr.shape
    return fr.permute(0, 1, 4, 2, 3).reshape(b, 3 * h, hh, ww).float().div_(255.0)


def augment(x: torch.Tensor, history: int, shift: int, gen: torch.Generator) -> torch.Tensor:
    b, c, h, w = x.shape
    if shift > 0:
        p = F.pad(x, (shift, shift, shift, shift), mode="replicate")
        dy = torch.randint(0, 2 * shift + 1, (b,), generator=gen)
        dx = torch.randint(0, 2 * shift + 1, (b,), generator=gen)
        ri = (dy[:, None] + torch.arange(h)[None])  # (B, h)
        ci = (dx[:, None] + torch.arange(w)[None])  # (B, w)
        p = torch.gather(p, 2, ri[:, None, :, None].expand(b, c, h, p.shape[3]))
        x = torch.gather(p, 3, ci[:, None, None, :].expand(b, c, h, w))
    # Colour jitter on the RGB channels of each frame; a 4th (depth) channel is only shifted.
    x = x.reshape(b, history, c // history, h, w)
    rgb, rest = x[:, :, :3], x[:, :, 3:]
    brightness = (torch.rand(b, 1, 1, 1, 1, generator=gen) - 0.5) * 0.2
    contrast = 1.0 + (torch.rand(b, 1, 1, 1, 1, generator=gen) - 0.5) * 0.3
    gain = 1.0 + (torch.rand(b, 1, 3, 1, 1, generator=gen) - 0.5) * 0.15
    mean = rgb.mean(dim=(2, 3, 4), keepdim=True)
    rgb = (((rgb - mean) * contrast + mean) * gain + brightness).clamp_(0.0, 1.0)
    return torch.cat([rgb, rest], 2).reshape(b, c, h, w)


@torch.no_grad()
def evaluate_split(model: ToolNet, data: dict, rows: np.ndarray, history: int) -> dict:
    model.eval()
    preds = []
    for i in range(0, len(rows), 256):
        r = rows[i:i + 256]
        logits, _ = model(batch_tensor(data["images"], r, data["ep_start"], history))
        preds.append(logits.argmax(-1).numpy())
    model.train()
    pred = np.concatenate(preds)
    lab = data["labels"][rows]
    out = {"all": float((pred == lab).all(1).mean())}
    for ax, name in enumerate("xyz"):
        out[name] = float((pred[:, ax] == lab[:, ax]).mean())
        move = lab[:, ax] != 1
        out[name + "_move"] = float((pred[move, ax] == lab[move, ax]).mean()) if move.any() else float("nan")
        stay = lab[:, ax] == 1
        out[name + "_stay"] = float((pred[stay, ax] == 1).mean()) if stay.any() else float("nan")
    return out


# --------------------------------------------------------------------------- training
def budget_progress(step: int, steps: int, elapsed_s: float, time_budget_s: float) -> float:
    """Training progress in [0, 1]: the larger of steps done and wall time used. The machine is
    shared: the wall-time budget keeps a run inside its slot whatever the load."""
    return max(step / steps, elapsed_s / time_budget_s if time_budget_s > 0 else 0.0)


def set_warmup_cosine_lr(opt: torch.optim.Optimizer, base_lr: float, progress: float) -> float:
    """Linear warm-up over the first 5 % of progress, then cosine decay to 0; returns the rate set."""
    lr = base_lr * min(1.0, progress / 0.05 + 0.02) * 0.5 * (1 + np.cos(np.pi * progress))
    for g in opt.param_groups:
        g["lr"] = lr
    return lr


def class_weights(labels: np.ndarray, power: float) -> tuple[np.ndarray, torch.Tensor]:
    """Per-axis label counts (+1) and weights (1 / freq) ** power, normalised to mean 1 per axis."""
    counts = np.stack([np.bincount(labels[:, ax], minlength=3) for ax in range(3)]) + 1.0
    weights = torch.tensor((counts.sum(1, keepdims=True) / counts) ** power, dtype=torch.float32)
    return counts, weights / weights.mean(1, keepdim=True)


def train(args: argparse.Namespace) -> None:
    torch.set_num_threads(args.threads)  # 1 on a loaded machine: see README (2 threads stall 30x there)
    torch.manual_seed(args.seed)
    t0 = time.time()
    data = load_store(args.data, args.camera, args.episodes)
    n, (h, w) = data["n_frames"], data["images"].shape[1:3]
    held = data["ep_index"] % args.holdout_every == 0 if args.holdout_every > 0 else np.zeros(n, bool)
    if args.final:  # train on everything (held-out numbers then are train numbers)
        held_rows, train_rows = np.flatnonzero(held), np.arange(n)
    else:
        held_rows, train_rows = np.flatnonzero(held), np.flatnonzero(~held)
    print(f"data: {args.data}: {data['n_episodes']} episodes, {n} frames, tool {h}x{w}, "
          f"{data['images'].nbytes / 2**20:.0f} MiB uint8; train {len(train_rows)} frames, held-out "
          f"{len(held_rows)} frames ({held.sum() and len(np.unique(data['ep_index'][held]))} episodes); "
          f"loaded in {time.time() - t0:.1f} s", flush=True)
    labels = torch.from_numpy(data["labels"])
    aux = torch.from_numpy(data["aux"])
    counts, class_w = class_weights(data["labels"][train_rows], args.weight_power)
    print("label counts (x, y, z) x (-1, 0, +1):", counts.astype(int).tolist(),
          "class weights:", np.round(class_w.numpy(), 2).tolist(), flush=True)

    model = ToolNet(args.history, h, w, args.width, args.keypoints, args.hidden, args.norm)
    if args.init:  # continue from a checkpoint (same architecture): a second training slot
        model.load_state_dict(torch.load(args.init, map_location="cpu", weights_only=False)["state_dict"])
        print(f"initialised from {args.init}", flush=True)
    model = model.to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.steps
    gen = torch.Generator().manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    print(f"model: {sum(p.numel() for p in model.parameters()) / 1e3:.0f} k parameters; at most {steps} steps "
          f"of {args.batch} (~{steps * args.batch / len(train_rows):.1f} epochs) or {args.time_budget:.0f} s",
          flush=True)
    t_train = time.time()
    loss_sum = acc_sum = 0.0
    k = 0
    step = 0
    while True:
        progress = budget_progress(step, steps, time.time() - t_train, args.time_budget)
        if progress >= 1.0:
            break
        step += 1
        lr = set_warmup_cosine_lr(opt, args.lr, progress)
        rows = rng.choice(train_rows, args.batch, replace=False)
        x = augment(batch_tensor(data["images"], rows, data["ep_start"], args.history), args.history, args.shift, gen)
        logits, aux_pred = model(x)
        target = labels[rows]
        ce = sum(F.cross_entropy(logits[:, ax], target[:, ax], weight=class_w[ax], label_smoothing=0.02)
                 for ax in range(3)) / 3
        loss = ce + args.aux_weight * F.smooth_l1_loss(aux_pred, aux[rows], beta=0.1)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        loss_sum += loss.item()
        acc_sum += float((logits.argmax(-1) == target).all(-1).float().mean())
        k += 1
        if step % args.log_every == 0:
            msg = (f"step {step} (progress {progress:.2f}, lr {lr:.1e}): loss {loss_sum / k:.4f}, "
                   f"train acc {acc_sum / k:.3f}, {time.time() - t_train:.0f} s")
            if len(held_rows):
                ev = evaluate_split(model, data, held_rows, args.history)
                msg += " | held-out " + " ".join(f"{key} {v:.3f}" for key, v in ev.items())
            print(msg, flush=True)
            loss_sum = acc_sum = 0.0
            k = 0
    train_s = time.time() - t_train
    if len(held_rows):
        ev = evaluate_split(model, data, held_rows, args.history)
        print(f"final after {step} steps: held-out " + " ".join(f"{key} {v:.3f}" for key, v in ev.items()), flush=True)
    ckpt = {"norm": args.norm, "steps_done": step, "state_dict": model.state_dict(), "camera": args.camera,
            "history": args.history,
            "image_size": [int(h), int(w)], "width": args.width, "keypoints": args.keypoints,
            "hidden": args.hidden, "data": str(args.data), "n_episodes": data["n_episodes"],
            "n_frames": int(n), "train_seconds": train_s, "args": vars(args)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, args.out)
    print(f"training time: {train_s:.0f} s ({train_s / 60:.1f} min) on {args.threads} thread(s); dataset "
          f"{data['n_episodes']} episodes, {n} frames; checkpoint {args.out}", flush=True)


def train_profile(args: argparse.Namespace) -> None:
    """``--model profile``: the same labels, loss and held-out split, on ``plate_profiles`` features."""
    torch.set_num_threads(args.threads)  # 1 on a loaded machine: see README (2 threads stall 30x there)
    torch.manual_seed(args.seed)
    t0 = time.time()
    data = load_store(args.data, args.camera, args.episodes)
    n, (h, w) = data["n_frames"], data["images"].shape[1:3]
    feats = np.concatenate([plate_profiles(data["images"][i:i + 512]) for i in range(0, n, 512)])
    held = data["ep_index"] % args.holdout_every == 0 if args.holdout_every > 0 else np.zeros(n, bool)
    held_rows = np.flatnonzero(held)
    train_rows = np.arange(n) if args.final else np.flatnonzero(~held)
    print(f"data: {args.data}: {data['n_episodes']} episodes, {n} frames, tool {h}x{w}; train {len(train_rows)} "
          f"frames, held-out {len(held_rows)}; profiles computed in {time.time() - t0:.1f} s", flush=True)

    def hist(rows: np.ndarray) -> np.ndarray:
        """Each row's last ``history`` frame indices, clamped to its episode's first frame."""
        return np.maximum(rows[:, None] + np.arange(-args.history + 1, 1)[None], data["ep_start"][rows][:, None])

    X = torch.from_numpy(feats)
    labels, aux = torch.from_numpy(data["labels"]), torch.from_numpy(data["aux"])
    counts, class_w = class_weights(data["labels"][train_rows], args.weight_power)
    model = ProfileNet(args.history, h, w, args.hidden)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    rng = np.random.default_rng(args.seed)

    def held_eval() -> dict:
        model.eval()
        with torch.no_grad():
            pred = model(X[hist(held_rows)])[0].argmax(-1).numpy()
        model.train()
        lab = data["labels"][held_rows]
        out = {"all": float((pred == lab).all(1).mean())}
        for ax, name in enumerate("xyz"):
            move = lab[:, ax] != 1
            out[name] = float((pred[:, ax] == lab[:, ax]).mean())
            out[name + "_move"] = float((pred[move, ax] == lab[move, ax]).mean())
        return out

    t_train = time.time()
    for step in range(1, args.steps + 1):
        progress = step / args.steps
        for g in opt.param_groups:
            g["lr"] = args.lr * min(1.0, progress / 0.05) * 0.5 * (1 + np.cos(np.pi * progress))
        rows = rng.choice(train_rows, args.batch, replace=False)
        x = X[hist(rows)]
        x = x * (1.0 + 0.02 * torch.randn(len(rows), 1, 1)) + 0.01 * torch.randn_like(x)  # mild noise
        logits, aux_pred = model(x)
        target = labels[rows]
        loss = sum(F.cross_entropy(logits[:, ax], target[:, ax], weight=class_w[ax], label_smoothing=0.02)
                   for ax in range(3)) / 3 + args.aux_weight * F.smooth_l1_loss(aux_pred, aux[rows], beta=0.1)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if step % args.log_every == 0 or step == args.steps:
            ev = held_eval() if len(held_rows) else {}
            print(f"step {step}/{args.steps}: loss {loss.item():.4f}, {time.time() - t_train:.0f} s | held-out "
                  + " ".join(f"{k} {v:.3f}" for k, v in ev.items()), flush=True)
    train_s = time.time() - t_train
    ckpt = {"model": "profile", "state_dict": model.state_dict(), "camera": args.camera, "history": args.history,
            "image_size": [int(h), int(w)], "hidden": args.hidden, "n_episodes": data["n_episodes"],
            "n_frames": int(n), "train_seconds": train_s, "args": vars(args)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, args.out)
    print(f"training time: {train_s:.0f} s ({train_s / 60:.1f} min) on {args.threads} thread(s); dataset "
          f"{data['n_episodes']} episodes, {n} frames; checkpoint {args.out}", flush=True)


# --------------------------------------------------------------------------- policy for datagen eval
class ToolCNNPolicy:
    """``reset(env, seed)`` / ``act(obs)`` on ``{"pixels": {"tool": HxWx3 uint8}}`` only."""

    def __init__(self, checkpoint: str, threads: int = 1) -> None:
        torch.set_num_threads(int(threads))
        ckpt = torch.load(checkpoint, map_location="cpu", weights_only=False)
        self.camera, self.history = ckpt["camera"], ckpt["history"]
        self.image_size = tuple(ckpt["image_size"])
        self.profile = ckpt.get("model") == "profile"
        if self.profile:
            self.model = ProfileNet(self.history, *self.image_size, ckpt["hidden"])
        else:
            self.model = ToolNet(self.history, *self.image_size, ckpt["width"], ckpt["keypoints"], ckpt["hidden"],
                                 ckpt.get("norm", False))
        self.model.load_state_dict(ckpt["state_dict"])
        self.model = self.model.to(memory_format=torch.channels_last).eval()
        self._frames: deque = deque(maxlen=self.history)

    def reset(self, env, seed=None) -> None:  # the env is not read: images only
        self._frames = deque(maxlen=self.history)

    @torch.no_grad()
    def act(self, obs) -> np.ndarray:
        frame = np.asarray(obs["pixels"][self.camera])
        if frame.shape[:2] != self.image_size:
            raise ValueError(f"{self.camera} gives {frame.shape[:2]}, the model was trained on {self.image_size}")
        if not self._frames:
            self._frames.extend([frame] * self.history)
        else:
            self._frames.append(frame)
        if self.profile:
            x = torch.from_numpy(plate_profiles(np.stack(self._frames))[None])
        else:
            x = torch.from_numpy(np.stack(self._frames)[None]).permute(0, 1, 4, 2, 3)
            x = x.reshape(1, 3 * self.history, *self.image_size).float().div_(255.0)
        logits, _ = self.model(x)
        return logits[0].argmax(-1).numpy().astype(np.int64)


def load(checkpoint: str, threads: int = 1) -> ToolCNNPolicy:
    """Policy factory for ``datagen eval --policy bench.learners.peg_stage_tool_cnn:load``."""
    return ToolCNNPolicy(checkpoint, threads)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("train")
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--camera", default="tool")
    p.add_argument("--episodes", type=int, default=None, help="first N episodes only")
    p.add_argument("--history", type=int, default=2)
    p.add_argument("--steps", type=int, default=3000, help="at most this many gradient steps")
    p.add_argument("--time-budget", type=float, default=900.0, help="stop training after this many s (0: off)")
    p.add_argument("--norm", action="store_true", help="BatchNorm after each conv (about 2x slower on CPU)")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--width", type=int, default=32)
    p.add_argument("--keypoints", type=int, default=32)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--shift", type=int, default=3)
    p.add_argument("--weight-power", type=float, default=0.5, help="class weight = (1/freq)^power")
    p.add_argument("--aux-weight", type=float, default=1.0)
    p.add_argument("--holdout-every", type=int, default=10, help="every K-th episode is held out (0: none)")
    p.add_argument("--final", action="store_true", help="train on the held-out episodes too")
    p.add_argument("--log-every", type=int, default=250)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads (at most 2 here); 1 under heavy load")
    p.add_argument("--init", default=None, help="start from this checkpoint's weights")
    p.add_argument("--model", default="cnn", choices=["cnn", "profile"],
                   help="cnn: the CNN on pixels; profile: MLP on fixed yellow-mask row/column profiles")
    args = parser.parse_args()
    (train_profile if args.model == "profile" else train)(args)


if __name__ == "__main__":
    main()
