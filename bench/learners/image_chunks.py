"""The image learners' core: camera images (RGB, or RGB-D) and joint angles -> action chunks.

Policy input per decision: the latest frame of each of a task's cameras (with ``depth``: its depth
image as a 4th channel) and the last one or two ``agent_pos``. No object pose goes in: the network
must find the objects in the images. Output: a chunk of ``horizon`` future actions (the arm's joint
targets relative to the latest measured joints, the rest absolute); the policy runs the first
``n_action_steps`` of each chunk, then predicts again (receding horizon).

Model: one small CNN per camera (4 convolutions -> 1x1 keypoint maps -> spatial soft-argmax, plus
global average pooling) -> an image feature; an auxiliary head predicts the task's object poses
from the image features (and joints) -- a **training-only target** read from the store's
``observation.environment_state``, never an input -- and the chunk MLP sees the image features,
that pose estimate and the joints. Loss: L1 on the normalised chunk + ``aux_weight`` x smooth-L1 on
the normalised pose. Augmentation: random shift (+-``shift`` px) and colour jitter (RGB only) per camera.

What differs per task is a :class:`Layout` (cameras, depth, agent_pos width, relative action dims,
the pose target, the command): ``lite6_grasp_images``, ``aloha_images`` and ``peg_side_images``
hold theirs. Data only through ``datagen.store.SequenceDataset`` (windows, episode-level split,
stats); frames are read once for the split's rows from the same store. Evaluated only with
``datagen eval``.
"""

from __future__ import annotations

import argparse
import collections
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from bench.learners.peg_stage_tool_cnn import augment, budget_progress, conv_bn, keypoint_features, set_warmup_cosine_lr
from bench.learners.state_chunks import Config, Normaliser, load_windows, mlp

#: Depth images enter as a 4th channel in [0, 1]: metres / DEPTH_SCALE_M, clipped (0 = invalid stays 0).
DEPTH_SCALE_M = 1.0


@dataclass(frozen=True)
class Layout:
    """What a task's image learner reads and writes: its cameras (with depth or not), the agent_pos
    width, the action dims predicted relative to the measured joints, the training-only pose target
    and how a raw action becomes a command."""

    cameras: tuple[str, ...]
    agent_dim: int
    joint_dims: tuple[int, ...]  # action dim i is relative to agent_pos dim i
    pose_target: Callable[[np.ndarray], np.ndarray]  # environment_state -> aux target
    pose_dim: int
    depth: bool = False  # each camera's depth image as a 4th input channel

    def describe_error(self, err: np.ndarray) -> str:
        """The pose head's validation error (absolute, (N, pose_dim)) in words."""
        return f"object position error {1000 * err.mean():.1f} mm"

    def command(self, action: np.ndarray) -> np.ndarray:
        """A raw predicted action -> the env's command (identity here)."""
        return action


def quantised_depth(depth: np.ndarray) -> np.ndarray:
    """(..., H, W) metres -> (..., H, W, 1) uint8 (DEPTH_SCALE_M -> 255): a channel beside RGB."""
    return (np.clip(np.asarray(depth) / DEPTH_SCALE_M, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)[..., None]


class CameraEncoder(nn.Module):
    """Image -> soft-argmax keypoints (x, y per map) + mean-pooled channels."""

    def __init__(self, height: int, width: int, c: int = 32, keypoints: int = 16, channels: int = 3) -> None:
        super().__init__()
        self.features = nn.Sequential(conv_bn(channels, c // 2, 5, 2, False), conv_bn(c // 2, c, 3, 2, False),
                                      conv_bn(c, c, 3, 1, False), conv_bn(c, c, 3, 1, False))
        self.keypoint_maps = nn.Conv2d(c, keypoints, 1)
        h, w = (height + 3) // 4, (width + 3) // 4
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], 1))
        self.log_temp = nn.Parameter(torch.zeros(()))
        self.dim = 2 * keypoints + c

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return keypoint_features(self, x)


class ChunkNet(nn.Module):
    """Per-camera encoders -> object-pose head; [image features, pose estimate, joints] -> action chunk."""

    def __init__(self, height: int, width: int, agent_in: int, chunk: int, hidden: int = 256,
                 width_c: int = 16, keypoints: int = 16, n_cameras: int = 2, pose_joints: bool = True,
                 detach_pose: bool = False, pose_dim: int = 5, channels: int = 3) -> None:
        super().__init__()
        self.pose_joints, self.detach_pose = pose_joints, detach_pose
        self.encoders = nn.ModuleList(CameraEncoder(height, width, width_c, keypoints, channels)
                                      for _ in range(n_cameras))
        feat = sum(e.dim for e in self.encoders)
        # The pose head sees the joints too: the wrist camera shows the cube relative to the gripper,
        # and only with the arm's pose does that become a position on the table.
        self.pose_head = (mlp(feat + agent_in, pose_dim, hidden, 2, 0.0) if pose_joints
                          else mlp(feat, pose_dim, hidden, 1, 0.0))
        self.policy = mlp(feat + pose_dim + agent_in, chunk, hidden, 3, 0.0)

    def forward(self, images: list[torch.Tensor], agent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feat = torch.cat([enc(img) for enc, img in zip(self.encoders, images)], 1)
        pose = self.pose_head(torch.cat([feat, agent], 1) if self.pose_joints else feat)
        # detach_pose: the chunk loss cannot reshape the pose estimate into a copy of the arm's motion
        policy_pose = pose.detach() if self.detach_pose else pose
        return self.policy(torch.cat([feat, policy_pose, agent], 1)), pose


def to_tensor(frames: np.ndarray) -> torch.Tensor:
    """(B, H, W, C) uint8 -> (B, C, H, W) float in [0, 1]."""
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float().div_(255.0)


def split_rows(ds) -> np.ndarray:
    """Store rows of the split's windows, in the dataset's order (one window per step)."""
    slices = [ds.store.episode_slice(int(e)) for e in ds.episodes]
    return np.concatenate([np.arange(s.start, s.stop) for s in slices])


def load_split(path: str, cfg: Config, split: str, cameras: tuple[str, ...], agent_steps: int,
               layout: Layout) -> dict[str, Any]:
    """Windows (the last ``agent_steps`` agent_pos + env state, relative action chunks) and the split's frames.
    With ``cfg.time_feature`` the agent input ends with the step index in the episode (the last column
    ``load_windows`` appends)."""
    obs, act, ds = load_windows(path, cfg, split)
    if not len(obs):
        return {"n": 0}
    rows = split_rows(ds)
    assert len(rows) == len(obs), "one window per step"
    frames = {cam: np.asarray(ds.store.array(f"observation.images.{cam}")[: ds.store.n_steps])[rows] for cam in cameras}
    if layout.depth:  # RGB-D: the depth image as a 4th channel
        for cam in cameras:
            depth = quantised_depth(ds.store.array(f"observation.depth.{cam}")[: ds.store.n_steps])[rows]
            frames[cam] = np.concatenate([frames[cam], depth], -1)
    joints = list(layout.joint_dims)
    relative = act.copy()
    relative[..., joints] -= obs[:, -1:, joints]
    agent = obs[:, -agent_steps:, :layout.agent_dim].reshape(len(obs), -1)
    env_state = obs[:, -1, layout.agent_dim:-1] if cfg.time_feature else obs[:, -1, layout.agent_dim:]
    if cfg.time_feature:
        agent = np.concatenate([agent, obs[:, -1, -1:]], 1)
    return {"n": len(obs), "agent": agent, "pose": layout.pose_target(env_state), "act": relative,
            "frames": frames, "episodes": len(ds.episodes)}


def train(args: argparse.Namespace, layout: Layout) -> None:
    """Train on ``args.data`` (a store with the layout's cameras) and save ``args.out``."""
    cameras = tuple(args.cameras.split(",")) if getattr(args, "cameras", None) else layout.cameras
    torch.set_num_threads(args.threads)  # 1: two threads stall on this loaded 2-core machine (README)
    torch.manual_seed(args.seed)
    cfg = Config(n_obs_steps=2, horizon=args.horizon, n_action_steps=args.n_action_steps, val_ratio=args.val_ratio,
                 seed=args.seed, episodes=args.episodes, time_feature=args.time_feature,
                 obs_keys=["observation.state", "observation.environment_state"])
    t0 = time.time()
    tr = load_split(args.data, cfg, "train", cameras, args.agent_steps, layout)
    va = load_split(args.data, cfg, "val", cameras, args.agent_steps, layout) if args.val_ratio > 0 else {"n": 0}
    h, w = tr["frames"][cameras[0]].shape[1:3]
    agent_n = Normaliser(tr["agent"].min(0), tr["agent"].max(0))
    pose_n = Normaliser(tr["pose"].min(0), tr["pose"].max(0))
    flat = tr["act"].reshape(-1, tr["act"].shape[-1])
    act_n = Normaliser(flat.min(0), flat.max(0))
    mib = sum(f.nbytes for f in tr["frames"].values()) / 2**20
    print(f"dataset {args.data}: {tr['episodes']} train episodes, {tr['n']} windows (val {va['n']}), "
          f"{'+'.join(cameras)} {h}x{w} ({mib:.0f} MiB uint8); loaded in {time.time() - t0:.1f} s", flush=True)

    def tensors(d: dict, rows: np.ndarray) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor, torch.Tensor]:
        imgs = [to_tensor(d["frames"][cam][rows]) for cam in cameras]
        agent = torch.from_numpy(agent_n.norm(d["agent"][rows]))
        y = torch.from_numpy(act_n.norm(d["act"][rows]).reshape(len(rows), -1))
        pose = torch.from_numpy(pose_n.norm(d["pose"][rows]))
        return imgs, agent, y, pose

    chunk = args.horizon * tr["act"].shape[-1]
    channels = int(tr["frames"][cameras[0]].shape[-1])  # 3, or 4 with depth
    model = ChunkNet(h, w, tr["agent"].shape[1], chunk, args.hidden, args.width, args.keypoints, len(cameras),
                     not args.pose_images_only, args.detach_pose, layout.pose_dim, channels)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    rng = np.random.default_rng(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    print(f"model: {sum(p.numel() for p in model.parameters()) / 1e3:.0f} k parameters; at most {args.steps} steps of "
          f"{args.batch} (~{args.steps * args.batch / tr['n']:.1f} epochs) or {args.time_budget:.0f} s", flush=True)

    @torch.no_grad()
    def validate() -> str:
        if not va["n"]:
            return ""
        model.eval()
        rows = np.arange(va["n"])[:: max(1, va["n"] // 512)]
        imgs, agent, y, pose = tensors(va, rows)
        pred, pose_pred = model(imgs, agent)
        model.train()
        err = np.abs(pose_n.denorm(pose_pred.numpy()) - va["pose"][rows])
        return f" | val chunk L1 {F.l1_loss(pred, y).item():.4f}, " + layout.describe_error(err)

    t1 = time.time()
    step, loss_sum, k = 0, 0.0, 0
    while True:
        progress = budget_progress(step, args.steps, time.time() - t1, args.time_budget)
        if progress >= 1.0:
            break
        step += 1
        lr = set_warmup_cosine_lr(opt, args.lr, progress)
        rows = rng.choice(tr["n"], args.batch, replace=False)
        imgs, agent, y, pose = tensors(tr, rows)
        imgs = [augment(x, 1, args.shift, gen) for x in imgs]  # a depth channel is shifted, not jittered
        pred, pose_pred = model(imgs, agent)
        loss = F.l1_loss(pred, y) + args.aux_weight * F.smooth_l1_loss(pose_pred, pose, beta=0.1)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        loss_sum, k = loss_sum + loss.item(), k + 1
        if step % args.log_every == 0:
            print(f"step {step} (progress {progress:.2f}, lr {lr:.1e}): loss {loss_sum / k:.4f}, "
                  f"{time.time() - t1:.0f} s" + validate(), flush=True)
            loss_sum, k = 0.0, 0
    train_s = time.time() - t1
    print(f"final after {step} steps{validate()}", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": model.state_dict(), "image_size": [int(h), int(w)], "cameras": list(cameras),
                "agent_norm": agent_n.state(), "act_norm": act_n.state(), "pose_norm": pose_n.state(),
                "horizon": args.horizon, "n_action_steps": args.n_action_steps, "act_dim": int(tr["act"].shape[-1]),
                "agent_in": int(tr["agent"].shape[1]), "hidden": args.hidden, "width": args.width,
                "keypoints": args.keypoints, "pose_joints": not args.pose_images_only, "detach_pose": args.detach_pose,
                "pose_dim": layout.pose_dim, "agent_steps": args.agent_steps, "steps_done": step,
                "time_feature": args.time_feature, "depth": layout.depth,
                "train_seconds": train_s,
                "n_train_episodes": tr["episodes"], "n_windows": tr["n"], "args": vars(args)}, args.out)
    print(f"training time {train_s:.0f} s ({train_s / 60:.1f} min, {step} steps) on {args.threads} thread(s); dataset "
          f"{tr['episodes']} train episodes, {tr['n']} windows; checkpoint {args.out}", flush=True)


class ImageChunkPolicy:
    """``reset(env, seed)`` / ``act(obs)`` on ``pixels`` (the checkpoint's cameras; with depth also
    ``depth``) + ``agent_pos`` only."""

    def __init__(self, checkpoint: str, layout: Layout, n_action_steps: int | None = None, threads: int = 1) -> None:
        torch.set_num_threads(int(threads))
        self.layout = layout
        ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
        self.cameras, self.image_size = tuple(ck["cameras"]), tuple(ck["image_size"])
        self.horizon, self.act_dim = ck["horizon"], ck["act_dim"]
        self.model = ChunkNet(*self.image_size, ck["agent_in"], self.horizon * self.act_dim, ck["hidden"],
                              ck["width"], ck["keypoints"], len(self.cameras), ck.get("pose_joints", False),
                              ck.get("detach_pose", False), ck.get("pose_dim", 5), 4 if ck.get("depth") else 3)
        self.depth = bool(ck.get("depth", False))
        self.agent_steps = ck.get("agent_steps", 2)
        self.time_feature = bool(ck.get("time_feature", False))
        self.model.load_state_dict(ck["state_dict"])
        self.model.eval()
        self.agent_n = Normaliser.from_state(ck["agent_norm"])
        self.act_n = Normaliser.from_state(ck["act_norm"])
        self.n_action_steps = int(n_action_steps or ck["n_action_steps"])
        self.reset(None)

    def reset(self, env: Any, seed: int | None = None) -> None:  # the env is not read
        self.history: collections.deque = collections.deque(maxlen=getattr(self, "agent_steps", 2))
        self.queue: collections.deque = collections.deque()
        self.t = 0  # steps since reset: the time feature

    @torch.no_grad()
    def _predict(self, obs: dict[str, Any]) -> np.ndarray:
        pixels = obs["pixels"]
        for cam in self.cameras:
            if pixels[cam].shape[:2] != self.image_size:
                raise ValueError(f"{cam} gives {pixels[cam].shape[:2]}, the model was trained on {self.image_size}")
        if self.depth and "depth" not in obs:
            raise ValueError("this model reads depth images: evaluate with --obs-type pixels_depth_agent_pos")
        frames = {cam: np.asarray(pixels[cam]) for cam in self.cameras}
        if self.depth:
            frames = {cam: np.concatenate([f, quantised_depth(obs["depth"][cam])], -1) for cam, f in frames.items()}
        imgs = [to_tensor(frames[cam][None]) for cam in self.cameras]
        agent = np.concatenate([*self.history, [self.t]] if self.time_feature else list(self.history))[None]
        y, _ = self.model(imgs, torch.from_numpy(self.agent_n.norm(agent).astype(np.float32)))
        chunk = self.act_n.denorm(y.numpy().reshape(self.horizon, self.act_dim))
        joints = list(self.layout.joint_dims)
        chunk[:, joints] += self.history[-1][joints]
        return chunk

    def act(self, obs: dict[str, Any]) -> np.ndarray:
        frame = np.asarray(obs["agent_pos"], np.float32)
        if not self.history:
            self.history.extend([frame] * self.history.maxlen)  # as SequenceDataset pads the episode start
        else:
            self.history.append(frame)
        if not self.queue:
            self.queue.extend(self._predict(obs)[: self.n_action_steps])
        self.t += 1
        return self.layout.command(self.queue.popleft().astype(np.float32))


def main(argv: list[str] | None, layouts: Mapping[str, Layout], doc: str | None) -> None:
    """The ``train`` command of a task module: its layouts by task name (``--task`` picks one when
    there are several) and its docstring."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("train")
    names = list(layouts)
    p.add_argument("--task", choices=names, default=names[0], help="which task's layout (pose target)")
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--episodes", type=int, default=0, help="first N episodes only (0: all)")
    p.add_argument("--cameras", default=None, help="comma-separated cameras of the store (default the layout's)")
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--n-action-steps", type=int, default=8)
    p.add_argument("--steps", type=int, default=6000, help="at most this many gradient steps")
    p.add_argument("--time-budget", type=float, default=1200.0, help="stop training after this many s (0: off)")
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--width", type=int, default=16, help="CNN channels")
    p.add_argument("--keypoints", type=int, default=16, help="soft-argmax keypoints per camera")
    p.add_argument("--shift", type=int, default=2)
    p.add_argument("--agent-steps", type=int, default=2, choices=[1, 2],
                   help="how many agent_pos frames go in (1: no joint velocity to copy the demo's motion from)")
    p.add_argument("--detach-pose", action="store_true", help="no chunk-loss gradient into the pose head")
    p.add_argument("--pose-images-only", action="store_true",
                   help="the pose head sees the image features only, not the joints too")
    p.add_argument("--aux-weight", type=float, default=1.0)
    p.add_argument("--time-feature", action="store_true",
                   help="the step index in the episode as an input (a scripted expert's waits are timed)")
    p.add_argument("--val-ratio", type=float, default=0.05)
    p.add_argument("--log-every", type=int, default=250)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    train(args, layouts[args.task])
