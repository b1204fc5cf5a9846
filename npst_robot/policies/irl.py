"""Maximum Entropy Deep IRL (Wulfmeier et al. 2015) on the latent spaces of DESIGN section 4.

A reward network R_theta maps phi(s) (optionally concatenated with the
normalised description of s) to a scalar. One IRL iteration:

1. evaluate R on every latent state;
2. soft value iteration in log space (discount ``gamma``) gives the MaxEnt
   policy pi(a|s) = exp(Q(s, a) - V(s));
3. forward propagation of the initial distribution through pi and the
   deterministic transition table, for the demos' horizon, gives the expected
   state-visitation frequencies E[D];
4. dL/dR = mu_D - E[D] (mu_D: the demos' mean visitation counts) is
   backpropagated into theta and the optimiser takes one step.

Everything is vectorised over the ``next_state[s, a]`` table (never a dense
S x A x S matrix), in float64. ``docs/irl.md`` maps the paper's equations to
the functions below and lists the defaults where the paper is silent.

Output files (:func:`save_reward`): ``reward.safetensors`` (the reward table
and the network's weights) and ``irl.json`` (provenance and the learning
curve), read back and validated by :func:`load_reward`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from npst_robot.envs.demos import Episode, load_demo_set
from npst_robot.io import atomic_write_bytes
from npst_robot.envs.latent import LatentSpace, latent_space
from npst_robot.paths import demos_dir, project_root
from npst_robot.policies.presets import load_preset, section

REWARD_FILE = "reward.safetensors"
META_FILE = "irl.json"
FORMAT_NAME = "npst-robot-irl-reward"
FORMAT_VERSION = 1
OPTIMIZERS = ("adam", "sgd")


# --------------------------------------------------------------------------- config


@dataclass(frozen=True)
class IRLConfig:
    """Hyperparameters of one MaxEnt Deep IRL run (the preset's ``[irl]`` section)."""

    gamma: float = 0.9
    """Discount of the soft value iteration (paper: 0.9)."""
    lr: float = 0.01
    """Learning rate of the reward network's optimiser (paper: 0.01)."""
    optimizer: str = "adam"
    """'adam' or 'sgd' (ours: the paper does not name it)."""
    hidden: tuple[int, ...] = (32, 32)
    """Widths of the reward MLP's ReLU hidden layers (ours)."""
    vi_tolerance: float = 1e-6
    """Soft value iteration stops when max_s |V_new(s) - V(s)| is below this."""
    vi_max_iterations: int = 500
    """Upper bound on soft value iteration sweeps per IRL iteration."""
    iterations: int = 5
    """IRL iterations (gradient steps on theta). Paper: catch content 5, catch styles 2, grid 5."""
    use_description: bool = False
    """Concatenate the normalised description of s to phi(s) as the network input."""
    weight_decay: float = 0.0
    """L2 penalty on theta: the prior term L_w = log P(w) of the paper's MaxEnt likelihood
    (Gaussian prior); 0 means a flat prior, as the paper's experiments imply."""

    def __post_init__(self):
        def bad(name, msg):
            raise ValueError(f"IRL config: {name} {msg}")

        if not (0.0 <= float(self.gamma) < 1.0):
            bad("gamma", f"must be in [0, 1), got {self.gamma!r}")
        if not (math.isfinite(float(self.lr)) and float(self.lr) > 0):
            bad("lr", f"must be a positive number, got {self.lr!r}")
        if self.optimizer not in OPTIMIZERS:
            bad("optimizer", f"must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        if not all(isinstance(h, int) and h > 0 for h in self.hidden):
            bad("hidden", f"must be a list of positive integers, got {list(self.hidden)!r}")
        if not (float(self.vi_tolerance) > 0):
            bad("vi_tolerance", f"must be positive, got {self.vi_tolerance!r}")
        if not (isinstance(self.vi_max_iterations, int) and self.vi_max_iterations >= 1):
            bad("vi_max_iterations", f"must be a positive integer, got {self.vi_max_iterations!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 0):
            bad("iterations", f"must be a non-negative integer, got {self.iterations!r}")
        if not (float(self.weight_decay) >= 0):
            bad("weight_decay", f"must be >= 0, got {self.weight_decay!r}")

    @classmethod
    def from_preset(cls, preset: dict | str, scenario: str, behaviour: str, **overrides) -> "IRLConfig":
        """The config of ``<scenario>_<behaviour>`` in a preset (dict, name or path), then ``overrides``.

        Overrides whose value is None are ignored (so CLI options can be passed through).
        """
        if not isinstance(preset, dict):
            preset = load_preset(preset)
        irl = section(preset, "irl")
        key = f"{scenario}_{behaviour}"
        iterations = section(preset, "irl", "iterations")
        if key not in iterations:
            raise ValueError(f"preset {preset.get('_path', preset.get('name'))}: "
                             f"missing [irl.iterations] {key}")
        values = {
            "gamma": float(irl.get("gamma", cls.gamma)),
            "lr": float(irl.get("lr", cls.lr)),
            "optimizer": str(irl.get("optimizer", cls.optimizer)),
            "hidden": tuple(irl.get("hidden", cls.hidden)),
            "vi_tolerance": float(irl.get("vi_tolerance", cls.vi_tolerance)),
            "vi_max_iterations": int(irl.get("vi_max_iterations", cls.vi_max_iterations)),
            "iterations": iterations[key],
            "use_description": bool(irl.get("use_description", {}).get(key, False)),
            "weight_decay": float(irl.get("weight_decay", cls.weight_decay)),
        }
        names = {f.name for f in fields(cls)}
        for k, v in overrides.items():
            if k not in names:
                raise ValueError(f"IRL config: unknown field {k!r}; valid: {', '.join(sorted(names))}")
            if v is not None:
                values[k] = tuple(v) if k == "hidden" else v
        return cls(**values)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d


# --------------------------------------------------------------------------- network


class RewardNet(nn.Module):
    """R_theta: a small MLP from the per-state input (phi, optionally description) to a scalar."""

    def __init__(self, n_inputs: int, hidden=(32, 32)):
        super().__init__()
        self.n_inputs = int(n_inputs)
        self.hidden = tuple(int(h) for h in hidden)
        layers: list[nn.Module] = []
        width = self.n_inputs
        for h in self.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, n_inputs) -> (N,) rewards."""
        return self.mlp(x).squeeze(-1)


def net_inputs(latent: LatentSpace, use_description: bool) -> np.ndarray:
    """The reward network's input for every latent state: (S, k) or (S, k + d) float32."""
    x = np.asarray(latent.features, dtype=np.float32)
    if use_description:
        x = np.concatenate([x, np.asarray(latent.description, dtype=np.float32)], axis=1)
    return np.ascontiguousarray(x)


# --------------------------------------------------------------------------- MDP pieces


def soft_value_iteration(reward: np.ndarray, next_state: np.ndarray, terminal: np.ndarray,
                         gamma: float, tolerance: float = 1e-6, max_iterations: int = 500,
                         v0: np.ndarray | None = None):
    """Soft (MaxEnt) value iteration in log space on a deterministic table.

    Q(s, a) = R(s) + gamma * V(next_state[s, a]);  V(s) = logsumexp_a Q(s, a);
    terminal states: V(s) = R(s) (no continuation, no log|A| bonus).
    Returns ``(Q (S, A), V (S,), sweeps, converged)``, float64.
    """
    r = np.asarray(reward, dtype=np.float64)
    nxt_t = np.ascontiguousarray(np.asarray(next_state).T)  # (A, S): contiguous per-action rows
    term = np.asarray(terminal, dtype=bool)
    any_term = bool(term.any())
    v = r.copy() if v0 is None else np.array(v0, dtype=np.float64)
    if any_term:
        v[term] = r[term]
    q = np.empty(nxt_t.shape, dtype=np.float64)
    n_actions = q.shape[0]
    converged, sweeps = False, 0
    for sweeps in range(1, int(max_iterations) + 1):
        # V(s) = R(s) + logsumexp_a gamma V(next[s, a]), computed in place (max trick)
        np.take(v, nxt_t, out=q)
        q *= gamma
        m = q[0].copy()
        for a in range(1, n_actions):
            np.maximum(m, q[a], out=m)
        q -= m
        np.exp(q, out=q)
        v_new = q.sum(axis=0)
        np.log(v_new, out=v_new)
        v_new += m
        v_new += r
        if any_term:
            v_new[term] = r[term]
        delta = float(np.max(np.abs(v_new - v)))
        v = v_new
        if not math.isfinite(delta):
            raise ValueError("soft value iteration diverged (non-finite values); "
                             "the reward is too large or not finite")
        if delta < tolerance:
            converged = True
            break
    np.take(v, nxt_t, out=q)
    q *= gamma
    q += r
    return q.T, v, sweeps, converged


def soft_policy(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """pi(a|s) = exp(Q(s, a) - logsumexp_a Q(s, a)), rows summing to 1: (S, A)."""
    m = q.max(axis=1, keepdims=True)
    z = np.exp(q - m)
    return z / z.sum(axis=1, keepdims=True)


def expected_svf(policy: np.ndarray, next_state: np.ndarray, initial: np.ndarray,
                 terminal: np.ndarray, horizon: int) -> np.ndarray:
    """Expected state-visitation counts E[D] over ``horizon`` time steps (states 0..horizon-1).

    D_0 = initial; D_{t+1}(s') = sum_{s non-terminal, a} D_t(s) pi(a|s) [next_state[s, a] = s'].
    Mass reaching a terminal state is counted at that step and then leaves.
    Without terminal states the result sums to ``horizon``.
    """
    n = len(initial)
    d = np.asarray(initial, dtype=np.float64).copy()
    total = np.zeros(n, dtype=np.float64)
    flat_next = np.asarray(next_state).ravel()
    pol = np.asarray(policy, dtype=np.float64)
    alive = ~np.asarray(terminal, dtype=bool)
    any_term = not bool(alive.all())
    for t in range(int(horizon)):
        total += d
        if t == horizon - 1:
            break
        if any_term:
            d = d * alive
        d = np.bincount(flat_next, weights=(pol * d[:, None]).ravel(), minlength=n)
    return total


def demo_svf(demo_indices: list[np.ndarray], n_states: int) -> np.ndarray:
    """mu_D: the mean over demos of each latent state's visitation count: (S,) float64."""
    counts = np.zeros(n_states, dtype=np.float64)
    for idx in demo_indices:
        counts += np.bincount(np.asarray(idx, dtype=np.int64), minlength=n_states)
    return counts / len(demo_indices)


def check_demo_indices(latent: LatentSpace, demo_indices) -> list[np.ndarray]:
    """Validated copies of the demos' latent index sequences (raises ValueError)."""
    if demo_indices is None or len(demo_indices) == 0:
        raise ValueError(f"no demonstrations for {latent.scenario}/{latent.behaviour}: "
                         "IRL needs at least one")
    out = []
    for i, idx in enumerate(demo_indices):
        a = np.asarray(idx)
        if a.ndim != 1 or len(a) == 0:
            raise ValueError(f"demo {i}: expected a non-empty 1-D array of latent states, "
                             f"got shape {a.shape}")
        if not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"demo {i}: latent states must be integers, got dtype {a.dtype}")
        bad = np.nonzero((a < 0) | (a >= latent.n_states))[0]
        if len(bad):
            t = int(bad[0])
            raise ValueError(f"demo {i}: latent state {int(a[t])} at step {t} is out of range "
                             f"0..{latent.n_states - 1} for {latent.scenario}/{latent.behaviour} "
                             "(demos of another scenario or env size?)")
        out.append(a.astype(np.int64))
    return out


def transitions_outside_model(latent: LatentSpace, demo_indices: list[np.ndarray]) -> int:
    """How many demo steps s -> s' no action of the latent model produces (0 for env-recorded demos)."""
    n = 0
    for idx in demo_indices:
        if len(idx) > 1:
            ok = (latent.next_state[idx[:-1]] == idx[1:, None]).any(axis=1)
            n += int((~ok).sum())
    return n


# --------------------------------------------------------------------------- IRL loop


@dataclass
class IRLResult:
    """What a MaxEnt Deep IRL run produced."""

    scenario: str
    behaviour: str
    config: IRLConfig
    seed: int
    reward: np.ndarray
    """R(s) for every latent state with the final network: (S,) float32."""
    net: RewardNet
    history: list[dict]
    """One record per evaluation: entry i is measured after i updates (iterations + 1 entries):
    ``iteration, feature_expectation_demo, feature_expectation_policy, feature_gap_l2,
    reward_min, reward_max, vi_sweeps, vi_converged`` (and ``grad_norm`` for updated entries)."""
    n_states: int
    feature_names: tuple[str, ...]
    horizon: int
    """Time steps of the forward propagation: the longest demo, in states."""
    mu_demo: np.ndarray
    """mu_D: the demos' mean visitation counts (S,)."""
    expected_svf: np.ndarray
    """E[D] under the final reward's MaxEnt policy (S,)."""
    transitions_outside_model: int = 0
    demos_terminate: bool | None = None
    """Every demo's last step is a termination (None when unknown: raw index input)."""
    preset: str | None = None
    """The preset's name (None when run from a bare config)."""
    demo_files: list[dict] = field(default_factory=list)
    """``{file, sha256, steps, terminated}`` per demo (files relative to ``demos_root``)."""
    demos_root: str | None = None
    env_kwargs: dict = field(default_factory=dict)
    """The env arguments the demos were recorded with (the latent space is built from them)."""
    timings: list[dict] = field(default_factory=list)
    """Seconds per evaluation: ``value_iteration_s, propagation_s, update_s`` (not saved)."""

    @property
    def feature_gap_l2(self) -> list[float]:
        """The L2 gap between demo and policy feature expectations after 0..iterations updates."""
        return [h["feature_gap_l2"] for h in self.history]


def _seeded_net(n_inputs: int, hidden, seed: int) -> RewardNet:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        net = RewardNet(n_inputs, hidden)
    return net.double()


def run_irl(latent: LatentSpace, demo_indices: list[np.ndarray], config: IRLConfig, seed: int = 0,
            callback: Callable[[dict], None] | None = None) -> IRLResult:
    """MaxEnt Deep IRL on a latent space from the demos' latent index sequences.

    ``callback(record)`` is called after each evaluation (``config.iterations + 1`` times).
    """
    demos = check_demo_indices(latent, demo_indices)
    S = latent.n_states
    horizon = max(len(d) for d in demos)
    mu_d = demo_svf(demos, S)
    phi = np.asarray(latent.features, dtype=np.float64)
    fe_demo = mu_d @ phi
    x = torch.from_numpy(net_inputs(latent, config.use_description).astype(np.float64))
    net = _seeded_net(x.shape[1], config.hidden, seed)
    opt_cls = torch.optim.Adam if config.optimizer == "adam" else torch.optim.SGD
    opt = opt_cls(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    mu_t = torch.from_numpy(mu_d)
    v = r_prev = None
    history: list[dict] = []
    svf = None
    timings: list[dict] = []
    for it in range(config.iterations + 1):
        t0 = time.perf_counter()
        r_t = net(x)
        r = r_t.detach().numpy()
        if not np.all(np.isfinite(r)):
            raise ValueError(f"IRL iteration {it}: the reward network produced non-finite "
                             "rewards (diverged; lower the learning rate)")
        if v is not None:  # warm start, corrected exactly for a uniform shift of R
            v = v + (r.mean() - r_prev.mean()) / (1.0 - config.gamma)
            v[latent.terminal] = r[latent.terminal]
        q, v, sweeps, converged = soft_value_iteration(
            r, latent.next_state, latent.terminal, config.gamma,
            config.vi_tolerance, config.vi_max_iterations, v0=v)
        r_prev = r
        t1 = time.perf_counter()
        pol = soft_policy(q, v)
        svf = expected_svf(pol, latent.next_state, latent.initial, latent.terminal, horizon)
        t2 = time.perf_counter()
        fe_pol = svf @ phi
        rec = {
            "iteration": it,
            "feature_expectation_demo": [float(f) for f in fe_demo],
            "feature_expectation_policy": [float(f) for f in fe_pol],
            "feature_gap_l2": float(np.linalg.norm(fe_demo - fe_pol)),
            "reward_min": float(r.min()),
            "reward_max": float(r.max()),
            "vi_sweeps": int(sweeps),
            "vi_converged": bool(converged),
        }
        if it < config.iterations:
            grad_r = mu_t - torch.from_numpy(svf)  # dL/dR (Wulfmeier et al., Eq. DMEF1)
            opt.zero_grad()
            loss = -(grad_r * r_t).sum()  # ascend L: descend -L
            loss.backward()
            norms = [p.grad.norm() for p in net.parameters() if p.grad is not None]
            grad_norm = float(torch.linalg.vector_norm(torch.stack(norms))) if norms else 0.0
            if not math.isfinite(grad_norm):
                raise ValueError(f"IRL iteration {it}: non-finite gradient")
            rec["grad_norm"] = grad_norm
            opt.step()
        t3 = time.perf_counter()
        timings.append({"value_iteration_s": t1 - t0, "propagation_s": t2 - t1, "update_s": t3 - t2})
        history.append(rec)
        if callback is not None:
            callback(rec)
    with torch.no_grad():
        reward = net(x).numpy().astype(np.float32)
    if not np.all(np.isfinite(reward)):
        raise ValueError("IRL: the final reward is not finite")
    return IRLResult(
        scenario=latent.scenario, behaviour=latent.behaviour, config=config, seed=int(seed),
        reward=reward, net=net.float(), history=history, n_states=S,
        feature_names=tuple(latent.feature_names), horizon=int(horizon), mu_demo=mu_d,
        expected_svf=svf, transitions_outside_model=transitions_outside_model(latent, demos),
        timings=timings,
    )


def _demo_file_record(ep: Episode, root: Path) -> dict:
    path = Path(ep.path) if ep.path is not None else None
    rec = {"file": None, "sha256": None, "steps": ep.length,
           "terminated": bool(ep.terminations[-1])}
    if path is not None:
        try:
            rec["file"] = str(path.resolve().relative_to(root.resolve()))
        except ValueError:
            rec["file"] = str(path)
        rec["sha256"] = "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()
    return rec


def _display_path(p: Path) -> str:
    try:
        return str(Path(p).resolve().relative_to(project_root()))
    except ValueError:
        return str(p)


def episodes_to_indices(latent: LatentSpace, episodes: list[Episode]) -> list[np.ndarray]:
    """The latent index sequence of each episode, checking scenario and behaviour."""
    if not episodes:
        raise ValueError(f"no demonstrations for {latent.scenario}/{latent.behaviour}")
    out = []
    for ep in episodes:
        where = ep.path or "<episode>"
        if ep.scenario != latent.scenario:
            raise ValueError(f"{where}: demo is for scenario {ep.scenario!r}, "
                             f"the latent space is {latent.scenario!r}")
        if ep.behaviour != latent.behaviour:
            raise ValueError(f"{where}: demo is behaviour {ep.behaviour!r}, "
                             f"the latent space is {latent.behaviour!r}")
        out.append(latent.indices(ep.states))
    return out


def learn_reward(scenario: str, behaviour: str, preset="fast", iterations: int | None = None,
                 demos_root=None, seed: int = 0, progress: bool = False,
                 callback: Callable[[dict], None] | None = None, **overrides) -> IRLResult:
    """Load the demo set, build the latent space and config, and run :func:`run_irl`.

    ``progress`` shows a progress bar on stderr; ``overrides`` are IRLConfig fields.
    """
    preset_doc = preset if isinstance(preset, dict) else load_preset(preset)
    config = IRLConfig.from_preset(preset_doc, scenario, behaviour, iterations=iterations, **overrides)
    episodes = load_demo_set(scenario, behaviour, root=demos_root)
    env_kwargs = episodes[0].env_kwargs
    for ep in episodes[1:]:
        if ep.env_kwargs != env_kwargs:
            raise ValueError(f"{ep.path}: env arguments {ep.env_kwargs} differ from "
                             f"{episodes[0].path}'s {env_kwargs}; one demo set needs one env")
    latent = latent_space(scenario, behaviour, **env_kwargs)
    indices = episodes_to_indices(latent, episodes)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.iterations + 1, desc=f"irl {scenario}/{behaviour}", leave=False)

    def cb(rec):
        if bar is not None:
            bar.update(1)
            bar.set_postfix(gap=f"{rec['feature_gap_l2']:.3g}")
        if callback is not None:
            callback(rec)

    try:
        result = run_irl(latent, indices, config, seed=seed, callback=cb)
    finally:
        if bar is not None:
            bar.close()
    root = Path(demos_root) if demos_root is not None else demos_dir()
    result.preset = str(preset_doc.get("name"))
    result.demos_terminate = all(bool(ep.terminations[-1]) for ep in episodes)
    result.demo_files = [_demo_file_record(ep, root) for ep in episodes]
    result.demos_root = _display_path(root)
    result.env_kwargs = dict(env_kwargs)
    return result


# --------------------------------------------------------------------------- files


def default_reward_dir(scenario: str, behaviour: str) -> Path:
    """``runs/irl/<scenario>-<behaviour>/`` under the project root."""
    return project_root() / "runs" / "irl" / f"{scenario}-{behaviour}"


def _metadata(result: IRLResult, reward_sha: str) -> dict:
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "scenario": result.scenario,
        "behaviour": result.behaviour,
        "preset": result.preset,
        "config": result.config.to_dict(),
        "seed": result.seed,
        "n_states": result.n_states,
        "feature_names": list(result.feature_names),
        "net": {"n_inputs": result.net.n_inputs, "hidden": list(result.net.hidden),
                "inputs": "phi+description" if result.config.use_description else "phi"},
        "env_kwargs": result.env_kwargs,
        "horizon": result.horizon,
        "demos_terminate": result.demos_terminate,
        "demos_root": result.demos_root,
        "demo_files": result.demo_files,
        "transitions_outside_model": result.transitions_outside_model,
        "reward_min": float(result.reward.min()),
        "reward_max": float(result.reward.max()),
        "history": result.history,
        "reward_file": REWARD_FILE,
        "reward_sha256": reward_sha,
    }


def save_reward(result: IRLResult, directory=None, overwrite: bool = False) -> Path:
    """Write ``reward.safetensors`` and ``irl.json`` atomically into ``directory``.

    Default directory: :func:`default_reward_dir`. Refuses to replace existing
    files unless ``overwrite`` (FileExistsError). Returns the directory.
    """
    from safetensors.torch import save as st_save

    directory = Path(directory) if directory is not None else default_reward_dir(
        result.scenario, result.behaviour)
    reward = np.asarray(result.reward, dtype=np.float32)
    if reward.shape != (result.n_states,) or not np.all(np.isfinite(reward)):
        raise ValueError("save_reward: the reward must be a finite (n_states,) array")
    if not overwrite:
        for name in (REWARD_FILE, META_FILE):
            if (directory / name).exists():
                raise FileExistsError(f"{directory / name} already exists; pass overwrite=True "
                                      "(CLI: --overwrite) to replace it")
    tensors = {"reward": torch.from_numpy(reward.copy())}
    for k, t in result.net.state_dict().items():
        tensors[f"net.{k}"] = t.detach().to(torch.float32).contiguous().clone()
    data = st_save(tensors, metadata={"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION),
                                      "scenario": result.scenario, "behaviour": result.behaviour})
    sha = "sha256:" + hashlib.sha256(data).hexdigest()
    meta = json.dumps(_metadata(result, sha), indent=1, allow_nan=False) + "\n"
    atomic_write_bytes(directory / REWARD_FILE, data, overwrite=overwrite)
    atomic_write_bytes(directory / META_FILE, meta.encode(), overwrite=overwrite)
    return directory


@dataclass
class RewardTable:
    """A saved IRL reward, validated."""

    reward: np.ndarray
    """R(s) per latent state: (n_states,) float32."""
    metadata: dict
    """The parsed ``irl.json``."""
    net_state: dict = field(default_factory=dict)
    """The reward network's weights (name -> tensor, without the 'net.' prefix)."""
    directory: Path | None = None

    @property
    def scenario(self) -> str:
        return self.metadata["scenario"]

    @property
    def behaviour(self) -> str:
        return self.metadata["behaviour"]

    @property
    def demos_terminate(self) -> bool | None:
        return self.metadata.get("demos_terminate")

    def net(self) -> RewardNet:
        """The reward network rebuilt from the metadata and loaded with the saved weights."""
        spec = self.metadata["net"]
        net = RewardNet(spec["n_inputs"], spec["hidden"])
        net.load_state_dict(self.net_state)
        return net


def load_reward(directory, latent: LatentSpace | None = None) -> RewardTable:
    """Read and validate a reward directory; raises ValueError naming the file and field.

    The table's size is checked against ``latent`` (default: the latent space
    of the metadata's scenario, behaviour and env arguments).
    """
    from safetensors.torch import load as st_load

    directory = Path(directory)
    meta_path, reward_path = directory / META_FILE, directory / REWARD_FILE

    def fail(path, fld, msg):
        raise ValueError(f"{path}: field '{fld}': {msg}")

    for p in (meta_path, reward_path):
        if not p.is_file():
            fail(p, "<file>", "no such file (not an IRL reward directory?)")
    try:
        meta = json.loads(meta_path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        fail(meta_path, "<file>", f"not valid JSON ({exc}); truncated or corrupted")
    if not isinstance(meta, dict):
        fail(meta_path, "<root>", "expected a JSON object")
    if meta.get("format") != FORMAT_NAME:
        fail(meta_path, "format", f"expected {FORMAT_NAME!r}, got {meta.get('format')!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        fail(meta_path, "format_version",
             f"version {meta.get('format_version')!r} is not supported (supported: {FORMAT_VERSION})")
    for key in ("scenario", "behaviour", "n_states", "net", "config"):
        if key not in meta:
            fail(meta_path, key, "missing")
    n = meta["n_states"]
    if not (isinstance(n, int) and not isinstance(n, bool) and n > 0):
        fail(meta_path, "n_states", f"expected a positive integer, got {n!r}")
    raw = reward_path.read_bytes()
    sha = meta.get("reward_sha256")
    if sha is not None and sha != "sha256:" + hashlib.sha256(raw).hexdigest():
        fail(reward_path, "<file>", f"checksum does not match {META_FILE}'s reward_sha256 "
                                    "(the files are from different runs, or one is corrupted)")
    try:
        tensors = st_load(raw)
    except Exception as exc:  # noqa: BLE001 - any parse failure of the header or data
        fail(reward_path, "<file>", f"not a readable safetensors file ({exc})")
    if "reward" not in tensors:
        fail(reward_path, "reward", "missing")
    reward = tensors["reward"].to(torch.float32).numpy()
    if reward.ndim != 1 or len(reward) != n:
        fail(reward_path, "reward", f"expected shape ({n},) from {META_FILE} n_states, "
                                    f"got {tuple(reward.shape)}")
    nonfinite = np.nonzero(~np.isfinite(reward))[0]
    if len(nonfinite):
        fail(reward_path, "reward", f"{len(nonfinite)} non-finite values (first at state "
                                    f"{int(nonfinite[0])}: {reward[nonfinite[0]]})")
    if latent is None:
        try:
            latent = latent_space(meta["scenario"], meta["behaviour"], **meta.get("env_kwargs", {}))
        except (TypeError, ValueError) as exc:
            fail(meta_path, "scenario", f"no latent space for it ({exc})")
    if (latent.scenario, latent.behaviour) != (meta["scenario"], meta["behaviour"]):
        fail(meta_path, "behaviour", f"reward is for {meta['scenario']}/{meta['behaviour']}, "
                                     f"the latent space is {latent.scenario}/{latent.behaviour}")
    if latent.n_states != n:
        fail(reward_path, "reward", f"{n} states, but the {latent.scenario}/{latent.behaviour} "
                                    f"latent space has {latent.n_states}")
    net_state = {k[len("net."):]: v for k, v in tensors.items() if k.startswith("net.")}
    return RewardTable(reward=reward, metadata=meta, net_state=net_state, directory=directory)


__all__ = [
    "IRLConfig", "IRLResult", "RewardNet", "RewardTable", "default_reward_dir", "demo_svf",
    "episodes_to_indices", "expected_svf", "learn_reward", "load_reward", "net_inputs", "run_irl",
    "save_reward", "soft_policy", "soft_value_iteration",
]
