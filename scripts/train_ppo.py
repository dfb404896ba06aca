#!/usr/bin/env python3
"""Train plumetrack's PPO tracking policy on its own flights in the simulator, and export it.

    .venv-train/bin/python scripts/train_ppo.py train --run runs/ppo/v1 --steps 1000000
    .venv-train/bin/python scripts/train_ppo.py train --run runs/ppo/v1 --steps 1500000   # goes on
    .venv-train/bin/python scripts/train_ppo.py train --run runs/ppo/v2 --init-from models/ppo_policy.onnx   # fine-tune
    .venv-train/bin/python scripts/train_ppo.py export --run runs/ppo/v1 --out models/ppo_policy.onnx
    .venv-train/bin/python scripts/train_ppo.py rate                                       # env steps/s
    .venv-train/bin/python scripts/train_ppo.py fly --policy models/ppo_policy.onnx        # its time in the plume

.venv-train comes from requirements-train.txt, with the environment binding built into it
(`VIRTUAL_ENV=$PWD/.venv-train .venv-train/bin/maturin develop --release -m nodes/sim/python/Cargo.toml`).

The environment is plume_sim's tracking task (`plumetrack_sim.PlumeTrackEnv`, the Rust physics,
camera and reward the simulator node runs), and the policy's actions move the simulated drone: PPO
learns from what its own actions do (the authors' training flew the PID and only rewarded the
policy's actions). What the policy sees and how it is trained (`ENV` and `PPO_ARGS` below):

- input: the dense-smoke mask rendered at 320 x 320 (perception's `smoke/mask` side), given the
  segmentation model's errors as measured in the loop (`ENV["noise"]`, from
  `plume_eval --mask-fidelity`: boundary offset, shift, missed frames, latency), reduced to 64 x 64
  by the function the DRL controller applies to `smoke/mask`; the last 3 masks stacked (0.2 s at the
  10 Hz decision rate, so the policy can see which way the plume moves);
- winds: the paper's four scenarios drawn around (`randomise_wind`: mean speed, amplitudes,
  frequencies, an extra crosswind sinusoid, a crosswind step, gusts) and starts drawn wider than the
  evaluation's (20-75 m downwind, 2-6 m up, heading within 15 degrees);
- network: the paper's CNN (conv 32/64/128, kernels 8/4/3, strides 4/2/2, ReLU, FC 512) shared by
  the actor and critic heads; the 7 actions and the reward of DESIGN section 3.

`train` is resumable: it checkpoints to `<run>/checkpoints/` every `--checkpoint-every` steps and a
later call with the same `--run` goes on from the newest checkpoint to `--steps` in all. Seeds are
fixed (`--seed`: environment i is seeded seed + i, torch and numpy seed). Reward curves:
`<run>/logs/progress.csv` (SB3's logger) and `<run>/monitor/*.monitor.csv` (every episode's return,
length, scenario and how it ended). torch runs one thread in each environment worker.

`--init-from` starts a new run from an exported policy instead of from random weights: the ONNX
file's actor (the CNN and the action head) is copied into the new model; its critic head is new,
so for the first `--critic-warmup` steps only the critic learns (the actor is frozen) and the
policy is not pushed around by advantages from an untrained value estimate.

`--end-outside-s` also ends an episode once the drone has been outside the plume for more than
that long (the vertical column density at its position under the observer's threshold: the
quantity t_R is scored on, tested at one point). The reward stays the paper's; what changes is
what letting the plume go costs the policy: the rest of the episode's reward, which the paper's
reward alone does not price (it scores each action against the mask's errors, and in the centre
region with the plume above or below, the only right action is a vertical one, whatever the
plume does sideways). It pushes only where going on is worth something, so it suits a policy
that already earns a positive return, as `--init-from` gives.

`export` writes the actor (features + action head, the /255 scaling inside the graph) to ONNX:
input `obs` uint8 [N, 3, 64, 64], outputs `logits` and `probs` float32 [N, 7]; checks it against
torch on observations from the environment (parity), and writes
`tests/fixtures/ppo_policy_golden.json` (observations and the torch outputs) for the Rust test that
runs the committed ONNX file in CI.
"""

import argparse
import collections
import glob
import json
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "fixtures" / "ppo_policy_golden.json"

# What the segmentation model's masks differ from ground truth by, measured in the loop with
# `plume_eval --seed-list 101 --duration 20 --mask-fidelity` (2408 frames of S, UL, UH, U3D;
# docs/results.md): no missed frame, the outline 9.2 ± 15.4 px outside the truth's, the centroid
# off by 5.1 px (x) and 6.2 px (y) sd; px of the 320 x 320 mask. Latency: the graph's frame ->
# segment p50, 50 ms (plume_eval's default, from bench_perception_node.py).
NOISE = dict(miss_prob=0.0, boundary_px_mean=9.2, boundary_px_sd=15.4, shift_px_sd=5.6, latency_s=0.05)

ENV = dict(
    obs_size=64,
    render_side=320,
    frame_stack=3,
    dt_s=0.1,
    scenarios=["S", "UL", "UH", "U3D"],
    randomise=True,
    randomise_wind=True,
    max_episode_s=120.0,
    noise=NOISE,
)

PPO_ARGS = dict(
    n_steps=256,          # per environment: 8 x 256 = 2048 steps per update
    batch_size=256,
    n_epochs=4,
    learning_rate=2.5e-4,
    gamma=0.99,
    gae_lambda=0.95,
    clip_range=0.1,
    ent_coef=0.01,
    vf_coef=0.5,
    max_grad_norm=0.5,
)
N_ENVS = 8


def make_env(rank: int, seed: int, monitor_dir: str | None, env_opts: dict):
    """A factory for environment `rank` (SubprocVecEnv calls it in the worker)."""

    def _init():
        import torch

        torch.set_num_threads(1)
        import plumetrack_sim
        from stable_baselines3.common.monitor import Monitor

        env = plumetrack_sim.PlumeTrackEnv(seed=seed + rank, **env_opts)
        env.reset(seed=seed + rank)
        if monitor_dir is not None:
            # a resumed run appends to its episodes' file (SB3 writes the header only to a new one)
            path = os.path.join(monitor_dir, f"env{rank}")
            fresh = not os.path.exists(path + ".monitor.csv")
            env = Monitor(env, path, info_keywords=("scenario", "end"), override_existing=fresh)
        return env

    return _init


def paper_cnn():
    """The features extractor class: the paper's CNN, sized for the observation it is given."""
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from torch import nn

    class PaperCNN(BaseFeaturesExtractor):
        """conv 32 k8 s4 → conv 64 k4 s2 → conv 128 k3 s2 (ReLU each) → flatten → FC 512 + ReLU."""

        def __init__(self, observation_space, features_dim: int = 512):
            super().__init__(observation_space, features_dim)
            c = observation_space.shape[0]
            self.cnn = nn.Sequential(
                nn.Conv2d(c, 32, 8, 4), nn.ReLU(),
                nn.Conv2d(32, 64, 4, 2), nn.ReLU(),
                nn.Conv2d(64, 128, 3, 2), nn.ReLU(),
                nn.Flatten(),
            )
            with torch.no_grad():
                n = self.cnn(torch.zeros(1, *observation_space.shape)).shape[1]
            self.linear = nn.Sequential(nn.Linear(n, features_dim), nn.ReLU())

        def forward(self, x):
            return self.linear(self.cnn(x))

    return PaperCNN


def newest_checkpoint(run: Path) -> tuple[Path, int] | None:
    best = None
    for p in glob.glob(str(run / "checkpoints" / "ppo_*_steps.zip")):
        m = re.search(r"ppo_(\d+)_steps\.zip$", p)
        if m and (best is None or int(m.group(1)) > best[1]):
            best = (Path(p), int(m.group(1)))
    return best


def load_actor_from_onnx(policy, path: Path) -> None:
    """Copies an exported actor's weights (`actor_module`'s names: features.*, head.*) into an SB3
    policy's features extractor and action head; anything missing or of another shape is an error."""
    import onnx
    import torch
    from onnx import numpy_helper

    weights = {i.name: numpy_helper.to_array(i) for i in onnx.load(str(path)).graph.initializer}
    for prefix, module in (("features.", policy.features_extractor), ("head.", policy.action_net)):
        state = module.state_dict()
        for name, value in state.items():
            w = weights.get(prefix + name)
            if w is None or tuple(w.shape) != tuple(value.shape):
                raise ValueError(f"{path}: no initializer {prefix + name} of shape {tuple(value.shape)} (is it an export of this network?)")
            state[name] = torch.from_numpy(w.copy())
        module.load_state_dict(state)


def set_actor_trainable(policy, trainable: bool) -> None:
    for module in (policy.features_extractor, policy.action_net):
        for p in module.parameters():
            p.requires_grad_(trainable)


def seconds_at_least_zero(text: str) -> float:
    """argparse type: a finite number of seconds >= 0."""
    v = float(text)
    if not (math.isfinite(v) and v >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, got {text}")
    return v


def cmd_train(a) -> int:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import SubprocVecEnv

    torch.set_num_threads(a.threads)
    run = a.run
    (run / "monitor").mkdir(parents=True, exist_ok=True)
    (run / "checkpoints").mkdir(parents=True, exist_ok=True)
    init = None
    if a.init_from:
        init = {"onnx": str(a.init_from), "critic_warmup_steps": a.critic_warmup}
    env_opts = {**ENV, "outside_timeout_s": a.end_outside_s} if a.end_outside_s else ENV
    config = {"env": env_opts, "ppo": PPO_ARGS, "n_envs": a.envs, "seed": a.seed, "init": init, "torch": torch.__version__}
    keys = ("env", "ppo", "n_envs", "seed", "init")
    cfg_path = run / "config.json"
    if cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        if {k: old.get(k) for k in keys} != {k: config[k] for k in keys}:
            print(f"train_ppo: {cfg_path} was made with another configuration; use a new --run", file=sys.stderr)
            return 2
    else:
        cfg_path.write_text(json.dumps(config, indent=2) + "\n")
    set_random_seed(a.seed)
    start = newest_checkpoint(run)
    # a resumed run seeds its environments anew from the step count, so it does not replay the
    # episodes it began with
    env_seed = a.seed * 1000 + (start[1] if start else 0)
    vec = SubprocVecEnv([make_env(i, env_seed, str(run / "monitor"), env_opts) for i in range(a.envs)], start_method="forkserver")
    if start:
        model = PPO.load(start[0], env=vec, device="cpu")
        print(f"train_ppo: resuming {start[0]} at {model.num_timesteps} steps")
    else:
        kwargs = dict(features_extractor_class=paper_cnn(), features_extractor_kwargs=dict(features_dim=512), net_arch=dict(pi=[], vf=[]))
        model = PPO("CnnPolicy", vec, policy_kwargs=kwargs, seed=a.seed, device="cpu", verbose=0, **PPO_ARGS)
        if a.init_from:
            load_actor_from_onnx(model.policy, a.init_from)
            print(f"train_ppo: actor from {a.init_from}; the critic alone learns for {a.critic_warmup} steps")
    model.set_logger(configure(str(run / "logs"), ["csv", "stdout"]))
    remaining = a.steps - model.num_timesteps
    if remaining <= 0:
        print(f"train_ppo: {run} already has {model.num_timesteps} steps (>= --steps {a.steps})")
        return 0
    t0 = time.monotonic()
    ckpt = CheckpointCallback(save_freq=max(1, a.checkpoint_every // a.envs), save_path=str(run / "checkpoints"), name_prefix="ppo")
    warmup = max(0, min(remaining, a.critic_warmup - model.num_timesteps)) if a.init_from else 0
    if warmup > 0:
        set_actor_trainable(model.policy, False)
        model.learn(total_timesteps=warmup, callback=ckpt, reset_num_timesteps=False, progress_bar=False)
        set_actor_trainable(model.policy, True)
    if remaining > warmup:
        model.learn(total_timesteps=remaining - warmup, callback=ckpt, reset_num_timesteps=False, progress_bar=False)
    wall = time.monotonic() - t0
    model.save(run / "checkpoints" / f"ppo_{model.num_timesteps}_steps")
    with open(run / "wall.jsonl", "a") as f:
        f.write(json.dumps({"until_steps": model.num_timesteps, "steps": remaining, "wall_s": round(wall, 1), "host_cpus": os.cpu_count()}) + "\n")
    print(f"train_ppo: {remaining} steps in {wall:.0f} s ({remaining / wall:.0f} steps/s); now {model.num_timesteps}")
    vec.close()
    return 0


def actor_module(model):
    """The actor as a torch module: uint8 observations → (logits, probs)."""
    import torch
    from torch import nn

    class Actor(nn.Module):
        def __init__(self, policy):
            super().__init__()
            self.features = policy.features_extractor
            self.mlp = policy.mlp_extractor
            self.head = policy.action_net

        def forward(self, obs):
            x = obs.to(torch.float32) / 255.0
            logits = self.head(self.mlp.forward_actor(self.features(x)))
            return logits, torch.softmax(logits, dim=-1)

    return Actor(model.policy).eval()


def sample_observations(n: int, seed: int) -> np.ndarray:
    """`n` observations from the training environment, flown by a fixed action cycle."""
    import plumetrack_sim

    env = plumetrack_sim.PlumeTrackEnv(seed=seed, **ENV)
    obs, _ = env.reset(seed=seed)
    out = []
    rng = np.random.default_rng(seed)
    while len(out) < n:
        for _ in range(int(rng.integers(3, 15))):
            obs, _, term, trunc, _ = env.step(int(rng.integers(0, 7)))
            if term or trunc:
                obs, _ = env.reset()
        out.append(obs)
    return np.stack(out)


def cmd_export(a) -> int:
    import onnxruntime as ort
    import torch
    from stable_baselines3 import PPO

    ck = Path(a.checkpoint) if a.checkpoint else (newest_checkpoint(a.run) or (None,))[0]
    if ck is None or not Path(ck).exists():
        print(f"train_ppo: no checkpoint in {a.run}/checkpoints (train first, or give --checkpoint)", file=sys.stderr)
        return 2
    model = PPO.load(ck, device="cpu")
    actor = actor_module(model)
    shape = model.observation_space.shape
    dummy = torch.zeros((1, *shape), dtype=torch.uint8)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(actor, (dummy,), str(a.out), input_names=["obs"], output_names=["logits", "probs"],
                      dynamic_axes={"obs": {0: "n"}, "logits": {0: "n"}, "probs": {0: "n"}}, opset_version=17, dynamo=False)
    obs = sample_observations(a.parity_frames, seed=a.seed)
    with torch.no_grad():
        t_logits, t_probs = (x.numpy() for x in actor(torch.from_numpy(obs)))
    sess = ort.InferenceSession(str(a.out), providers=["CPUExecutionProvider"])
    o_logits, o_probs = sess.run(["logits", "probs"], {"obs": obs})
    err_l, err_p = float(np.abs(t_logits - o_logits).max()), float(np.abs(t_probs - o_probs).max())
    same_argmax = float((t_logits.argmax(1) == o_logits.argmax(1)).mean())
    print(f"train_ppo: {a.out} from {ck}; parity on {len(obs)} observations: max |Δlogit| {err_l:.2e}, max |Δprob| {err_p:.2e}, same arg-max {same_argmax:.3f}")
    if err_p > 1e-4 or same_argmax < 1.0:
        print("train_ppo: torch and ONNX Runtime disagree", file=sys.stderr)
        return 1
    keep = obs[: a.golden_frames]
    golden = {
        "model": a.out.name,
        "checkpoint": str(ck),
        "shape": list(shape),
        # each observation's pixels as bits (1 = 255), most significant first, in hex
        "observations_bits_hex": [np.packbits(o.reshape(-1) > 0).tobytes().hex() for o in keep],
        "logits": t_logits[: a.golden_frames].round(6).tolist(),
        "probs": t_probs[: a.golden_frames].round(7).tolist(),
    }
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(golden) + "\n")
    print(f"train_ppo: {GOLDEN.relative_to(ROOT)}: {len(keep)} observations with torch's outputs")
    return 0


def cmd_rate(a) -> int:
    """Environment steps per second of one worker (no learning), for sizing a run."""
    import plumetrack_sim

    env = plumetrack_sim.PlumeTrackEnv(seed=1, **ENV)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < a.seconds:
        _, _, term, trunc, _ = env.step(int(rng.integers(0, 7)))
        n += 1
        if term or trunc:
            env.reset()
    dt = time.monotonic() - t0
    print(f"train_ppo: {n / dt:.0f} env steps/s on one core ({1e3 * dt / n:.2f} ms a step)")
    return 0


def cmd_fly(a) -> int:
    """Fly an exported policy (arg-max) in the training environment and say how long it stays in
    the plume: per episode its wind, how it ended, the share of decisions inside the plume and the
    longest time outside; then the totals."""
    import onnxruntime as ort
    import plumetrack_sim

    sess = ort.InferenceSession(str(a.policy), providers=["CPUExecutionProvider"])
    env = plumetrack_sim.PlumeTrackEnv(seed=a.seed, **ENV)
    steps = inside = 0
    ends = collections.Counter()
    for k in range(a.episodes):
        obs, _ = env.reset(seed=a.seed + k)
        n = n_in = 0
        longest = 0.0
        while True:
            logits = sess.run(["logits"], {"obs": obs[None]})[0]
            obs, _, terminated, truncated, info = env.step(int(np.argmax(logits[0])))
            n += 1
            n_in += info["inside_plume"]
            longest = max(longest, info["outside_s"])
            if terminated or truncated:
                break
        steps, inside = steps + n, inside + n_in
        ends[info["end"]] += 1
        print(f"episode {k}: {info['scenario']}, {info['end']} after {n} decisions, inside {100 * n_in / n:.1f} %, longest outside {longest:.1f} s")
    print(f"train_ppo: {a.policy}, {a.episodes} episodes (seeds {a.seed}..{a.seed + a.episodes - 1}): inside the plume "
          f"{100 * inside / steps:.1f} % of {steps} decisions; ends {dict(sorted(ends.items()))}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train (or go on training) a run")
    t.add_argument("--run", type=Path, required=True, help="run folder (outside the repository's tracked files; runs/ is ignored)")
    t.add_argument("--steps", type=int, default=1_000_000, help="total environment steps of the run")
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--envs", type=int, default=N_ENVS, help="environment worker processes")
    t.add_argument("--threads", type=int, default=2, help="torch threads of the learner")
    t.add_argument("--checkpoint-every", type=int, default=50_000, help="steps between checkpoints")
    t.add_argument("--init-from", type=Path, help="a new run starts from this exported policy (ONNX) instead of random weights")
    t.add_argument(
        "--end-outside-s",
        type=seconds_at_least_zero,
        default=0.0,
        help="also end an episode when the drone has been outside the plume for more than this many seconds "
        "(the env's outside_timeout_s: the observer's test at the drone's position; 0, the default: never)",
    )
    t.add_argument("--critic-warmup", type=int, default=50_000, help="with --init-from: steps in which only the critic learns")
    e = sub.add_parser("export", help="export a run's actor to ONNX, check parity, write the golden outputs")
    e.add_argument("--run", type=Path, required=True)
    e.add_argument("--checkpoint", help="a checkpoint .zip (default: the run's newest)")
    e.add_argument("--out", type=Path, default=ROOT / "models" / "ppo_policy.onnx")
    e.add_argument("--seed", type=int, default=7, help="seed of the parity observations")
    e.add_argument("--parity-frames", type=int, default=256)
    e.add_argument("--golden-frames", type=int, default=8)
    r = sub.add_parser("rate", help="measure one environment worker's steps per second")
    r.add_argument("--seconds", type=float, default=10.0)
    f = sub.add_parser("fly", help="fly an exported policy in the training environment: its time inside the plume")
    f.add_argument("--policy", type=Path, default=ROOT / "models" / "ppo_policy.onnx")
    f.add_argument("--episodes", type=int, default=24)
    f.add_argument("--seed", type=int, default=5000, help="episode k is reset with seed + k")
    a = ap.parse_args()
    return {"train": cmd_train, "export": cmd_export, "rate": cmd_rate, "fly": cmd_fly}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
