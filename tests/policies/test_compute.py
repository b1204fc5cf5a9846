"""Where and how the networks compute (policies/compute.py) and the training paths it selects."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from npst_robot.envs.latent import latent_space
from npst_robot.policies import compute as compute_mod
from npst_robot.policies.checkpoints import load_checkpoint, save_checkpoint
from npst_robot.policies.compute import CPU_ONLY, ComputeConfig, DeviceError, job_threads
from npst_robot.policies.qlearning import QLearningConfig, train_qnet
from npst_robot.policies.qnets import build_qnet

torch.set_num_threads(1)

BF16 = compute_mod.cpu_bf16_native()


def test_preset_tables_and_scenario_override():
    preset = {"name": "t", "device": {"precision": "bf16", "optimizer": "foreach", "grid": {"precision": "fp32"}}}
    assert ComputeConfig.from_preset(preset, "catch").precision == "bf16"
    grid = ComputeConfig.from_preset(preset, "grid")
    assert grid.precision == "fp32" and grid.optimizer == "foreach"
    assert ComputeConfig.from_preset(preset, "grid", precision="auto").precision == "auto"
    assert ComputeConfig.from_preset({"name": "empty"}, "grid") == ComputeConfig()
    assert ComputeConfig.from_preset("fast", "grid").precision == "fp32"   # the shipped preset's choice
    assert ComputeConfig.from_preset("fast", "catch").precision == "auto"


@pytest.mark.parametrize("table, match", [({"device": "tpu"}, "device.device"),
                                          ({"precision": "fp16"}, "device.precision"),
                                          ({"optimizer": "sgd"}, "device.optimizer"),
                                          ({"threads": -1}, "device.threads"),
                                          ({"channels_last": "yes"}, "device.channels_last"),
                                          ({"speed": 3}, "unknown keys")])
def test_bad_device_tables_name_the_key(table, match):
    with pytest.raises(ValueError, match=match):
        ComputeConfig.from_preset({"name": "t", "device": table}, "grid")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA GPU")
def test_cuda_without_a_gpu_is_refused_and_auto_falls_back_to_cpu():
    with pytest.raises(DeviceError, match="no CUDA GPU"):
        ComputeConfig(device="cuda").torch_device()
    assert ComputeConfig(device="auto").torch_device().type == "cpu"


def test_bf16_follows_the_hardware(monkeypatch):
    monkeypatch.setattr(compute_mod, "cpu_bf16_native", lambda: False)
    monkeypatch.setattr(compute_mod, "cuda_available", lambda: False)
    assert not ComputeConfig(precision="auto").use_bf16()
    with pytest.raises(DeviceError, match="no native bf16"):
        ComputeConfig(precision="bf16").use_bf16()
    monkeypatch.setattr(compute_mod, "cpu_bf16_native", lambda: True)
    assert ComputeConfig(precision="auto").use_bf16() and not ComputeConfig(precision="fp32").use_bf16()


def test_job_threads_share_the_cores():
    assert job_threads(1, cores=8, busy=0) == 8 and job_threads(2, cores=8, busy=0) == 4
    assert job_threads(3, cores=2, busy=0) == 1


def test_job_threads_leave_the_busy_cores_to_the_work_already_there():
    assert job_threads(1, cores=2, busy=1) == 1     # beside another training: one thread, not two on one core
    assert job_threads(1, cores=8, busy=3) == 5
    assert job_threads(2, cores=8, busy=3) == 4     # the share is the smaller bound
    assert job_threads(1, cores=2, busy=5) == 1     # an overloaded machine still gets one


_STAT = """cpu  {a} 0 {b} {c} 0 0 0 0 0 0
cpu0 {a0} 0 0 {c0} 0 0 0 0 0 0
cpu1 {a1} 0 0 {c1} 5 0 0 0 0 0
intr 123 4 5
ctxt 999
"""


def test_cpu_ticks_read_the_per_cpu_lines_of_proc_stat(tmp_path):
    from npst_robot.policies.compute import _cpu_ticks

    stat = tmp_path / "stat"
    stat.write_text(_STAT.format(a=30, b=2, c=70, a0=10, c0=40, a1=20, c1=30))
    assert _cpu_ticks(stat) == {0: (10, 50), 1: (20, 55)}  # the aggregate line is left out; iowait counts idle
    assert _cpu_ticks(tmp_path / "absent") is None
    stat.write_text("intr 1 2 3\n")
    assert _cpu_ticks(stat) is None


def test_busy_cores_measure_the_cpus_now_not_the_load_average(monkeypatch):
    from npst_robot.policies import compute

    monkeypatch.setattr(os, "getloadavg", lambda: (1.9, 0.0, 0.0))  # a build that ended a minute ago
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)

    def samples(*pairs):
        it = iter(pairs)
        monkeypatch.setattr(compute, "_cpu_ticks", lambda path="/proc/stat": next(it))

    samples({0: (100, 1000), 1: (100, 1000)}, {0: (101, 1030), 1: (102, 1030)})   # both cores idle now
    assert compute.busy_cores(2, sample_s=0) == 0
    samples({0: (100, 1000), 1: (100, 1000)}, {0: (130, 1030), 1: (101, 1030)})   # one training on core 0
    assert compute.busy_cores(2, sample_s=0) == 1
    samples({0: (100, 1000), 1: (100, 1000)}, {0: (130, 1030), 1: (129, 1030)})
    assert compute.busy_cores(2, sample_s=0) == 2
    samples({0: (0, 0), 1: (0, 0), 2: (0, 0)}, {0: (30, 30), 1: (0, 30), 2: (30, 30)})  # cpu 2 is not ours
    assert compute.busy_cores(2, sample_s=0) == 1
    samples({0: (0, 0), 1: (0, 0)}, {0: (0, 30), 1: (0, 30)})
    assert compute.job_threads(1, cores=2) == 2   # idle now: both cores, whatever the load average says


def test_busy_cores_fall_back_on_the_load_average(monkeypatch):
    from npst_robot.policies import compute

    monkeypatch.setattr(compute, "_cpu_ticks", lambda path="/proc/stat": None)  # no /proc/stat here
    monkeypatch.setattr(os, "getloadavg", lambda: (1.4, 0.0, 0.0))
    assert compute.busy_cores(2) == 1 and job_threads(1, cores=2) == 1
    monkeypatch.setattr(os, "getloadavg", lambda: (0.2, 0.0, 0.0))
    assert compute.busy_cores(2) == 0 and job_threads(1, cores=2) == 2
    monkeypatch.setattr(os, "getloadavg", lambda: (9.0, 0.0, 0.0))
    assert compute.busy_cores(4) == 4 and job_threads(1, cores=4) == 1

    def no_load():
        raise OSError("no load average")

    monkeypatch.setattr(os, "getloadavg", no_load)
    assert compute.busy_cores(2) == 0


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="needs the kernel's /proc/stat (Linux)")
def test_busy_cores_see_a_process_that_keeps_a_core_busy():
    from npst_robot.policies.compute import busy_cores

    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)  # let it start spinning
        assert busy_cores(64, sample_s=0.5) >= 1
    finally:
        burner.kill()
        burner.wait()


@pytest.mark.parametrize("kind", ["fused", "foreach", "loop"])
def test_every_adam_kernel_takes_the_same_step(kind):
    torch.manual_seed(0)
    ref, other = torch.nn.Linear(8, 4), torch.nn.Linear(8, 4)
    other.load_state_dict(ref.state_dict())
    x = torch.randn(16, 8)
    for net, opt in ((ref, torch.optim.Adam(ref.parameters(), lr=1e-2, foreach=False)),
                     (other, ComputeConfig(optimizer=kind).adam(other.parameters(), 1e-2))):
        for _ in range(5):
            opt.zero_grad()
            net(x).square().mean().backward()
            opt.step()
    for a, b in zip(ref.parameters(), other.parameters()):
        assert torch.allclose(a, b, atol=1e-6)
    moved = sum((a - b).abs().sum().item() for a, b in zip(ref.parameters(), torch.nn.Linear(8, 4).parameters()))
    assert moved > 0


@pytest.mark.parametrize("size", [80, 16])
def test_drqn_unroll_is_the_same_function_as_forward(size):
    """catch (6400 features: the one-projection path) and grid (256: nn.LSTM's kernel)."""
    torch.manual_seed(0)
    net = build_qnet("drqn", (1, size, size), 3)
    x = torch.rand(4, 6, 1, size, size)
    ref, _ = net(x)
    assert torch.allclose(net.unroll(x), ref, atol=1e-5)
    net.unroll(x).sum().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())


@pytest.mark.parametrize("scenario", ["catch", "grid"])
@pytest.mark.parametrize("separate_target", [True, False])
def test_drqn_loss_skipping_the_padding_is_the_same_loss_and_gradient(scenario, separate_target):
    """Windows shorter than L are padded; skipping the padded frames leaves loss and gradients as they were."""
    import copy
    import dataclasses

    from npst_robot.policies.agent import CODECS
    from npst_robot.policies.qlearning import _drqn_loss
    from npst_robot.policies.replay_buffer import ReplayBuffer

    size, codec = {"catch": 80, "grid": 16}[scenario], CODECS[scenario]
    rb, rng = ReplayBuffer(400, (size, size), stack=1), np.random.default_rng(4)

    def frame():                                                       # sparse stored frames, as both envs draw
        return ((rng.random((size, size)) < 0.1) * codec.scale).astype(np.uint8)

    for length in (5, 11, 20, 3, 14):                                  # episodes shorter and longer than L
        rb.start_episode(frame())
        for k in range(length):
            rb.add(int(rng.integers(3)), float(rng.normal()), frame(), k == length - 1)
    seq = rb.sample_sequences(24, 8, 2, np.random.default_rng(7))
    assert seq.lengths.min() < 8 and seq.lengths.max() == 8          # short windows are there to skip
    torch.manual_seed(0)
    net = build_qnet("drqn", (1, size, size), 3)
    target = copy.deepcopy(net) if separate_target else net
    results = []
    for batch in (dataclasses.replace(seq, lengths=None), seq):
        net.zero_grad(set_to_none=True)
        loss = _drqn_loss(net, target, batch, codec, 0.9, CPU_ONLY)
        loss.backward()
        results.append((loss.item(), [p.grad.clone() for p in net.parameters()]))
    (full, full_grads), (skipped, skipped_grads) = results
    assert skipped == pytest.approx(full, rel=1e-5)
    for a, b in zip(full_grads, skipped_grads):
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-7)
    assert sum(g.abs().sum().item() for g in full_grads) > 0


def test_kept_rows_are_the_real_steps_of_each_window_and_stay_where_the_lengths_are():
    from npst_robot.policies.qnets import kept_rows

    lengths = np.array([2, 0, 4, 3])                                   # with t = 4, window 2 is full: frames 0..3
    for given, t in ((lengths, 4), (torch.as_tensor(lengths), 5)):
        rows = kept_rows(given, t)
        expected = [b * t + k for b in range(len(lengths)) for k in range(t) if k <= lengths[b]]
        assert rows.tolist() == expected and rows.device.type == "cpu"


def _train(scenario, arch, compute, seed=3, batch_size=8, train_every=2):
    L = latent_space(scenario, "fall")
    cfg = QLearningConfig(exploration_episodes=1, training_episodes=1, replay_size=500, batch_size=batch_size,
                          target_update_every=10, drqn_sequence=4, drqn_burn_in=1, train_every=train_every)
    return train_qnet(scenario, "fall", arch, L.features[:, 0], False, cfg, seed=seed, latent=L, compute=compute)


@pytest.mark.parametrize("arch", ["sqn", "drqn"])
def test_bf16_training_is_deterministic_and_returns_an_fp32_cpu_net(arch, tmp_path, monkeypatch):
    # A CPU without native bf16 refuses precision "bf16" (it would be emulated and slower); the path
    # itself runs there all the same, so it is tested on every CPU, allowed past that check here.
    if not BF16:
        monkeypatch.setattr(compute_mod, "cpu_bf16_native", lambda: True)
    fast = ComputeConfig(precision="bf16", channels_last=True, optimizer="fused")
    # Five small updates (batch 4, one every 8 steps of the training episode) are enough to
    # tell bf16 from fp32 and to show determinism, and bf16 is slow where it is emulated.
    small = {"batch_size": 4, "train_every": 8}
    a, b = _train("catch", arch, fast, **small), _train("catch", arch, fast, **small)
    assert a.summary["compute"]["precision"] == "bf16"
    for (name, va), vb in zip(a.net.state_dict().items(), b.net.state_dict().values()):
        assert torch.equal(va, vb), name
        assert va.dtype == torch.float32 and va.device.type == "cpu" and va.is_contiguous(), name
    ref = _train("catch", arch, CPU_ONLY, **small)
    differs = any(not torch.equal(va, vr) for va, vr in zip(a.net.state_dict().values(), ref.net.state_dict().values()))
    assert differs, "the bf16 path trained bit-identically to fp32: autocast did not take effect"
    path = save_checkpoint(a.net, tmp_path / "model", {"arch": arch, "scenario": "catch", "behaviour": "fall",
                                                        "obs_shape": [1 if arch == "drqn" else 4, 80, 80],
                                                        "n_actions": 3})
    loaded = load_checkpoint(path, arch=arch, scenario="catch")
    assert all(torch.equal(x, y) for x, y in zip(loaded.net.state_dict().values(), a.net.state_dict().values()))


def test_the_reference_path_is_the_plain_loop():
    res = _train("grid", "dqn", CPU_ONLY)
    assert res.summary["compute"] == {"device": "cpu", "precision": "fp32", "channels_last": False,
                                      "optimizer": "loop", "threads": torch.get_num_threads()}
    assert np.isfinite(res.curve[-1]["loss"])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU on this machine: the CUDA path is not run")
@pytest.mark.parametrize("arch", ["dqn", "drqn"])
def test_training_on_cuda_returns_a_cpu_net(arch):
    res = _train("grid", arch, ComputeConfig(device="cuda"))
    assert res.summary["compute"]["device"] == "cuda"
    assert all(v.device.type == "cpu" for v in res.net.state_dict().values())


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA GPU")
@pytest.mark.parametrize("argv", [["train", "--scenario", "grid", "--behaviour", "fall", "--arch", "sqn"],
                                  ["evaluate", "--scenario", "grid", "--vanilla"],
                                  ["evaluate", "--scenario", "grid"],
                                  ["transfer", "--scenario", "grid", "--style", "fall", "--arch", "sqn"],
                                  ["run", "--style", "fall"],
                                  ["irl", "--scenario", "grid", "--behaviour", "fall"],
                                  ["strength", "--scenario", "grid"],
                                  ["reproduce", "--scenario", "grid"]])
def test_commands_refuse_cuda_without_a_gpu_before_any_work(argv, tmp_path, capsys):
    """A device this machine lacks is a bad environment: exit 2 on every command, before any work."""
    from npst_robot.app.cli.main import main

    extra = ["--out", str(tmp_path / "out")]
    assert main([*argv, *extra, "--device", "cuda"]) == 2
    assert "no CUDA GPU" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


_HOLD = """
import sys, time
from npst_robot.policies.compute import claim_cores
print(claim_cores(int(sys.argv[1]), cores=int(sys.argv[2]), directory=sys.argv[3]), flush=True)
time.sleep(float(sys.argv[4]))
"""


def _holder(tmp_path, n, cores, seconds):
    return subprocess.Popen([sys.executable, "-c", _HOLD, str(n), str(cores), str(tmp_path), str(seconds)],
                            stdout=subprocess.PIPE, text=True)


def test_core_claims_leave_other_commands_the_cores_they_hold(tmp_path, monkeypatch):
    from npst_robot.policies import compute

    other = _holder(tmp_path, 1, 2, 30)
    try:
        assert other.stdout.readline().strip() == "1"  # the other command holds core 0
        assert compute.claim_cores(2, cores=2, directory=tmp_path) == 1
        monkeypatch.setenv(compute.CORE_LOCKS_ENV, str(tmp_path))
        monkeypatch.setattr(compute, "busy_cores", lambda cores: 0)  # an idle machine by its load average
        assert compute.claimed_job_threads(1, cores=2) == 1 and len(compute._held) == 1
        assert compute.set_job_threads(ComputeConfig(threads=0)) == 1  # the claimed share, not both cores
    finally:
        other.kill()
        other.wait()
    assert compute.claim_cores(2, cores=2, directory=tmp_path) == 2  # the claim ended with its process
    compute.release_cores()
    assert compute._held == []


def test_two_commands_started_together_split_the_cores(tmp_path):
    procs = [_holder(tmp_path, 2, 2, 3) for _ in range(2)]
    try:
        got = [int(p.stdout.readline()) for p in procs]
    finally:
        for p in procs:
            p.kill()
            p.wait()
    assert sum(got) == 2  # never both cores each, as the load average of an idle machine would give
