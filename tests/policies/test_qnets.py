import pytest
import torch

from npst_robot.policies.qnets import build_qnet, default_frames, feature_map_sizes, n_parameters


def test_keras_same_padding_feature_maps():
    assert feature_map_sizes(80) == [20, 10, 10]
    assert feature_map_sizes(16) == [4, 2, 2]
    net = build_qnet("dqn", (4, 80, 80), 3)
    x = torch.zeros(2, 4, 80, 80)
    shapes = []
    for layer in net.convs:
        x = layer(x)
        if isinstance(layer, torch.nn.Conv2d):
            shapes.append(tuple(x.shape[-2:]))
    assert shapes == [(20, 20), (10, 10), (10, 10)]
    net = build_qnet("dqn", (4, 16, 16), 4)
    x = torch.zeros(1, 4, 16, 16)
    sizes = [tuple((x := layer(x)).shape[-2:]) for layer in net.convs if True][::2]
    assert sizes == [(4, 4), (2, 2), (2, 2)]


def test_parameter_counts():
    assert n_parameters(build_qnet("dqn", (4, 80, 80), 3)) == 3_356_835
    assert n_parameters(build_qnet("dqn", (4, 16, 16), 4)) == 211_620
    # SQN: conv(32,8,4) then fc512 on 20x20x32 (catch) / 4x4x32 (grid)
    assert n_parameters(build_qnet("sqn", (4, 16, 16), 4)) == (4 * 32 * 64 + 32) + (512 * 512 + 512) + (512 * 4 + 4)


@pytest.mark.parametrize("arch", ["dqn", "sqn", "drqn"])
def test_output_shapes(arch):
    c = default_frames(arch)
    net = build_qnet(arch, (c, 16, 16), 4)
    if arch == "drqn":
        q, (h, cell) = net(torch.zeros(3, 5, 1, 16, 16))
        assert q.shape == (3, 5, 4) and h.shape == (1, 3, 256)
        q1, hidden = net(torch.zeros(3, 1, 16, 16))
        assert q1.shape == (3, 4)
        # carrying the hidden state step by step equals running the sequence
        seq = torch.rand(1, 4, 1, 16, 16)
        full, _ = net(seq)
        hid, steps = None, []
        for t in range(4):
            q_t, hid = net(seq[:, t], hid)
            steps.append(q_t)
        assert torch.allclose(torch.stack(steps, 1), full, atol=1e-5)
    else:
        assert net(torch.zeros(3, c, 16, 16)).shape == (3, 4)


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown architecture 'cnn'"):
        build_qnet("cnn", (4, 16, 16), 4)
    with pytest.raises(ValueError, match="DRQN takes one frame"):
        build_qnet("drqn", (4, 16, 16), 4)
