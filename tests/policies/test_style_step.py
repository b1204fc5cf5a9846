"""The style step: the fast torch path equals scipy's L-BFGS-B iteration."""

import numpy as np
import pytest
import torch

from npst_robot.policies.qnets import build_qnet
from npst_robot.policies.artifacts import shipped_model_dir
from npst_robot.policies.style_step import (flat_weights, frozen_copy, lbfgsb_factor, lbfgsb_one_iteration,
                                            params_of, ratio_step, style_step, weight_distance, RATIO_ITERATIONS)


def _adam_moved(arch, size=16, n_actions=4, lr=0.01, seed=0):
    """A style net S and a copy G moved by one Adam step toward another net's outputs."""
    torch.manual_seed(seed)
    frames = 1 if arch == "drqn" else 4
    s, c = build_qnet(arch, (frames, size, size), n_actions), build_qnet(arch, (frames, size, size), n_actions)
    g = build_qnet(arch, (frames, size, size), n_actions)
    g.load_state_dict(s.state_dict())
    x = torch.rand(8, 1, 1, size, size) if arch == "drqn" else torch.rand(8, frames, size, size)
    out = lambda net: net(x)[0] if arch == "drqn" else net(x)
    opt = torch.optim.Adam(g.parameters(), lr=lr)
    loss = torch.nn.functional.mse_loss(out(g), out(c).detach())
    loss.backward()
    opt.step()
    return g, s


def _both_paths(g, s, objective):
    w_s = frozen_copy(s)
    fast, ref = params_of(g), [p.detach().clone() for p in g.parameters()]
    x0 = flat_weights(fast)
    info = style_step(fast, w_s, objective, solver="torch")
    style_step(ref, w_s, objective, solver="scipy")
    return x0, flat_weights(fast), flat_weights(ref), info


@pytest.mark.parametrize("arch", ["dqn", "drqn"])
@pytest.mark.parametrize("objective", ["norm", "squared"])
def test_torch_style_step_matches_scipy_on_a_network(arch, objective):
    g, s = _adam_moved(arch)
    x0, fast, ref, info = _both_paths(g, s, objective)
    assert info["distance_before"] > 1.0  # one Adam step at lr 0.01 moves the net far
    assert np.linalg.norm(fast - x0) > 0.5  # the step did something
    assert np.linalg.norm(fast - ref) <= 1e-6 * np.linalg.norm(ref)


@pytest.mark.parametrize("objective", ["norm", "squared"])
def test_torch_style_step_matches_scipy_on_shipped_nets(objective):
    paths = [shipped_model_dir("grid", b, "sqn") / "model.safetensors" for b in ("content", "nervous")]
    if not all(p.exists() for p in paths):
        pytest.skip("shipped grid models not present")
    from npst_robot.policies.checkpoints import load_checkpoint

    c, s = (load_checkpoint(p).net for p in paths)
    x0, fast, ref, info = _both_paths(c, s, objective)
    if objective == "squared":
        assert np.linalg.norm(fast - ref) <= 1e-6 * np.linalg.norm(ref)
        return
    # The unsquared norm on this pair is the ill-conditioned case of docs/npst.md ("Fast style step"):
    # dcsrch brackets the kink at w_S and scipy's own n-dimensional result moves with 1e-11 rounding
    # (numpy's BLAS thread count alone moves it by 4 % of ||w||). Both paths must still end on the ray
    # from x0 through w_S, within a few hundredths of the distance from w_S.
    w_s = flat_weights(params_of(s))
    ray = x0 - w_s
    distance = float(np.linalg.norm(ray))
    for end in (fast, ref):
        c_end = float(np.dot(end - w_s, ray)) / distance**2
        assert np.linalg.norm(end - w_s - c_end * ray) <= 1e-6 * distance  # on the ray
        assert abs(c_end) <= 0.06
    assert info["distance_after"] == pytest.approx(float(np.linalg.norm(fast - w_s)), rel=1e-5)


def test_norm_iteration_lands_near_the_style_weights():
    """The paper's literal step: the line search runs into the kink at w_S."""
    g, s = _adam_moved("dqn")
    w_s = frozen_copy(s)
    info = style_step(params_of(g), w_s, "norm")
    assert info["distance_after"] < 0.05 * info["distance_before"]


@pytest.mark.parametrize("distance", [0.6, 1.0, 3.0, 9.5])
def test_squared_iteration_moves_one_unit_between_half_and_ten(distance):
    # closed form: the first trial (a unit move) satisfies both Wolfe conditions
    c = lbfgsb_factor(distance, distance / 10, "squared")
    assert abs(distance * c - (distance - 1.0)) < 1e-9


def test_squared_iteration_beyond_ten_extrapolates():
    assert 1000.0 * lbfgsb_factor(1000.0, 1.0, "squared") < 999.0 - 1.0


def test_factor_reduction_equals_scipy_on_a_vector():
    rng = np.random.default_rng(1)
    target = rng.normal(size=5000)
    for objective in ("norm", "squared"):
        for distance in (0.7, 4.0, 13.7, 60.0):
            r = rng.normal(size=5000)
            r *= distance / np.linalg.norm(r)
            ref = lbfgsb_one_iteration(target + r, target, objective)
            c = lbfgsb_factor(distance, float(np.abs(r).max()), objective)
            assert np.linalg.norm(target + c * r - ref) <= 1e-9 * np.linalg.norm(ref)


def test_no_step_when_scipy_would_stop_on_the_gradient_test():
    # max |r_i| / D <= 1e-5: scipy's initial projected-gradient test stops before iterating
    assert lbfgsb_factor(2.0, 1e-6, "norm") == 1.0
    assert lbfgsb_factor(0.0, 0.0, "norm") == 1.0


def test_interpolation_is_exact():
    g, s = _adam_moved("sqn")
    w_s, before = frozen_copy(s), flat_weights(params_of(g))
    info = style_step(params_of(g), w_s, "interpolate", eta=0.25)
    expected = before + 0.25 * (flat_weights(w_s) - before)
    assert np.allclose(flat_weights(params_of(g)), expected, atol=1e-6)
    assert info["distance_after"] == pytest.approx(0.75 * info["distance_before"], rel=1e-5)
    assert weight_distance(params_of(g), w_s) == pytest.approx(info["distance_after"])


def test_bad_objective_and_solver_are_refused():
    g, s = _adam_moved("sqn")
    with pytest.raises(ValueError, match="style objective"):
        style_step(params_of(g), frozen_copy(s), "cosine")
    with pytest.raises(ValueError, match="solver"):
        style_step(params_of(g), frozen_copy(s), "norm", solver="numpy")


def _tensors_near(target, offsets):
    """Copies of ``target`` with ``offsets`` (index in the flat first tensor -> value) added."""
    moved = [t.clone() for t in target]
    flat = moved[0].view(-1)
    for i, v in offsets.items():
        flat[i] += v
    return moved


@pytest.mark.parametrize("offsets, moves", [({3: 2e-6, 10: -1e-6}, False),  # 2 max|r| <= gtol: scipy stops
                                            ({3: 1e-5}, True)])  # tiny D, bound below gtol, max above: it moves
def test_squared_gradient_test_on_tiny_distances(offsets, moves):
    torch.manual_seed(0)
    target = [torch.randn(1000, 1000, dtype=torch.float64), torch.randn(7, dtype=torch.float64)]
    fast, ref = _tensors_near(target, offsets), _tensors_near(target, offsets)
    start = flat_weights(fast)
    style_step(fast, target, "squared", solver="torch")
    style_step(ref, target, "squared", solver="scipy")
    a, b = flat_weights(fast), flat_weights(ref)
    assert np.array_equal(b, start) != moves  # what scipy itself does
    assert np.abs(a - b).max() <= 1e-12


def test_distance_is_float64_accurate_on_large_float32_tensors():
    torch.manual_seed(0)
    target = [torch.randn(3_000_001), torch.randn(4096 * 3), torch.randn(5)]
    params = [t + 1e-2 * torch.randn_like(t) for t in target]
    reference = np.sqrt(sum(float(((p.double() - t.double()) ** 2).sum()) for p, t in zip(params, target)))
    info = style_step([p.clone() for p in params], target, "interpolate", eta=0.0)
    assert info["distance_before"] == pytest.approx(reference, rel=1e-7)
    assert weight_distance(params, target) == pytest.approx(reference, rel=1e-12)


def test_the_solver_choice_picks_the_path():
    g, s = _adam_moved("sqn")
    w_s = frozen_copy(s)
    fast = style_step(params_of(g), w_s, "norm", solver="torch")
    g2, _ = _adam_moved("sqn")
    ref = style_step(params_of(g2), w_s, "norm", solver="scipy")
    assert np.isfinite(fast["factor"]) and abs(fast["factor"]) < 1.0  # the closed-form factor
    assert np.isnan(ref["factor"])  # scipy on the flat vector reports no factor
    assert fast["distance_after"] == pytest.approx(ref["distance_after"], rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("objective", ["norm", "squared"])
def test_objective_gradients_are_the_true_gradients(objective):
    from scipy.optimize import check_grad

    from npst_robot.policies.style_step import _objective

    fg = _objective(objective)
    rng = np.random.default_rng(3)
    target = rng.normal(size=20)
    for scale in (0.3, 2.0, 9.0):
        x = target + scale * rng.normal(size=20)
        err = check_grad(lambda v: fg(v, target)[0], lambda v: fg(v, target)[1], x)
        assert err <= 1e-5 * max(1.0, np.linalg.norm(fg(x, target)[1])), (objective, scale, err)


@pytest.mark.parametrize("distance,max_abs,objective,moves", [
    (0.1, 1.5e-6, "norm", True),      # gradient max |r_i| / D = 1.5e-5 > gtol: one iteration
    (2.0, 1e-6, "norm", False),       # 5e-7 <= gtol: scipy stops first
    (1.0, 6e-6, "squared", True),     # 2 max |r_i| = 1.2e-5 > gtol
    (1.0, 4e-6, "squared", False),    # 8e-6 <= gtol
])
def test_gradient_test_per_objective(distance, max_abs, objective, moves):
    # (A norm vector that scipy's test stops needs 1e10 weights: the decision alone here.)
    assert (lbfgsb_factor(distance, max_abs, objective) != 1.0) == moves


@pytest.mark.parametrize("max_abs,moves", [(6e-6, True), (4e-6, False)])
def test_squared_gradient_test_matches_scipy_on_a_vector(max_abs, moves):
    n, distance = 100, 3e-5
    r = np.full(n, np.sqrt((distance ** 2 - max_abs ** 2) / (n - 1)))
    r[0] = max_abs
    assert np.isclose(np.linalg.norm(r), distance) and np.abs(r).max() == max_abs
    x1 = lbfgsb_one_iteration(r, np.zeros(n), "squared")
    assert (not np.array_equal(x1, r)) == moves  # what scipy itself does
    c = lbfgsb_factor(distance, max_abs, "squared")
    np.testing.assert_allclose(c * r, x1, rtol=1e-9, atol=1e-15)


def test_when_the_exact_gradient_maximum_is_needed():
    from npst_robot.policies.style_step import _needs_gtol_test

    # norm: the largest gradient entry is at least 1/sqrt(n): below gtol only from 1e10 weights on
    assert _needs_gtol_test("norm", 1.0, 10**10) and not _needs_gtol_test("norm", 1.0, 10**10 - 10**6)
    assert _needs_gtol_test("norm", 1e6, 10**10)  # independent of the distance
    # squared: 2 D / sqrt(n)
    assert _needs_gtol_test("squared", 5e-5, 100) and not _needs_gtol_test("squared", 5.1e-5, 100)


def _ratio_setup(seed=0):
    torch.manual_seed(seed)
    params = [torch.randn(5, 4), torch.randn(3)]
    target = [torch.randn(5, 4), torch.randn(3)]
    start = [p.clone() for p in params]
    # a content loss that grows with the distance from the start point (as moving toward w_S does)
    loss = lambda: float(sum(((p - s) ** 2).sum() for p, s in zip(params, start)))  # noqa: E731
    return params, target, start, loss


def test_ratio_step_takes_the_largest_step_that_keeps_the_loss_under_the_goal():
    params, target, start, loss = _ratio_setup()
    full = float(sum(((t - s) ** 2).sum() for t, s in zip(target, start)))
    goal = 0.25 * full  # loss(c) = c^2 full, so c = 0.5
    info = ratio_step(params, target, loss, goal)
    c = 1.0 - info["factor"]
    assert abs(c - 0.5) <= 2.0 ** -RATIO_ITERATIONS
    assert info["loss_after"] <= goal and loss() == pytest.approx(info["loss_after"])
    for p, s, t in zip(params, start, target):  # the point lies on the segment from w_G to w_S
        assert torch.allclose(p, s + c * (t - s), atol=1e-6)
    assert info["distance_after"] == pytest.approx((1 - c) * info["distance_before"], rel=1e-6)


def test_ratio_step_stays_put_when_the_content_loss_is_already_above_the_goal():
    params, target, start, _ = _ratio_setup(1)
    info = ratio_step(params, target, lambda: 5.0, 1.0)
    assert info["factor"] == 1.0 and all(torch.equal(p, s) for p, s in zip(params, start))


def test_style_step_refuses_the_ratio_objective():
    params, target, _, _ = _ratio_setup(2)
    with pytest.raises(ValueError, match="ratio_step"):
        style_step(params, target, "ratio")
