# PyTorch side of pgl-nn's parity proof (docs/NN.md). The network and update are exactly those of
# shared/bench/torch_reference.py (agent FC+ReLU -> LSTMCell -> FC, LSTM mixer with softplus
# weights, target pass, masked TD loss, clip 10, Adam 5e-4), with the sizes as parameters.
#
# Usage:
#   python3 scripts/torch_fixtures.py make OUT.safetensors
#       Writes the small fixture crates/nn/tests/fixtures/reference_update.safetensors: initial
#       weights, one batch, the loss and every gradient of the first update, the gradient norm,
#       the losses of 3 updates and the weights after them. Made once; the Rust tests only read it.
#   python3 scripts/torch_fixtures.py check DIR
#       Re-checks a folder written by `pglqmix debug dump-update --out DIR` (any size): loads its
#       weights and batch into torch, runs the same update, compares loss, gradients and the
#       weights after the step, prints the largest differences and exits 1 on a mismatch.
import sys
import torch, torch.nn as nn, torch.nn.functional as F
from safetensors.torch import load_file, save_file

torch.set_num_threads(2)


class Agent(nn.Module):
    def __init__(s, obs, h, a):
        super().__init__(); s.fc1 = nn.Linear(obs, h); s.cell = nn.LSTMCell(h, h); s.q = nn.Linear(h, a)

    def step(s, o, h, c):
        h, c = s.cell(F.relu(s.fc1(o)), (h, c)); return s.q(h), h, c


class Mixer(nn.Module):
    def __init__(s, n, h):
        super().__init__(); s.cell = nn.LSTMCell(n * h, h); s.w = nn.Linear(h, n); s.b = nn.Linear(h, 1)


class Net(nn.Module):
    def __init__(s, n, obs, h, a):
        super().__init__(); s.n, s.h = n, h; s.agent = Agent(obs, h, a); s.mixer = Mixer(n, h)

    def agents(s, obs):  # obs [T, BN, OBS]
        bn = obs.shape[1]; h = obs.new_zeros(bn, s.h); c = obs.new_zeros(bn, s.h); qs, hs = [], []
        for o in obs:
            q, h, c = s.agent.step(o, h, c); qs.append(q); hs.append(h)
        return qs, hs

    def mix(s, qv, hs, b):
        h = hs[0].new_zeros(b, s.h); c = hs[0].new_zeros(b, s.h); out = []
        for q, ha in zip(qv, hs):
            h, c = s.mixer.cell(ha.reshape(b, s.n * s.h), (h, c))
            out.append((F.softplus(s.mixer.w(h)) * q).sum(1, keepdim=True) + s.mixer.b(h))
        return torch.cat(out, 1).t()  # [T, B]


def make_update(net, target, opt, obs, act, rew, mask, n, gamma=0.99, clip=10.0):
    T, B = rew.shape
    grads = {}

    def update():
        with torch.no_grad():
            tq, th = target.agents(obs)
            qtot_t = target.mix([q.max(1).values.reshape(B, n) for q in tq], th, B)
            y = rew + gamma * qtot_t[1:]
        qs, hs = net.agents(obs[:T])
        chosen = [q.gather(1, a).reshape(B, n) for q, a in zip(qs, act)]
        qtot = net.mix(chosen, hs, B)
        loss = (((qtot - y) * mask) ** 2).sum() / mask.sum()
        opt.zero_grad(set_to_none=True); loss.backward()
        grads.clear(); grads.update({k: p.grad.detach().clone() for k, p in net.named_parameters()})
        norm = nn.utils.clip_grad_norm_(net.parameters(), clip); opt.step()
        return loss.item(), norm.item()

    return update, grads


def make(path):
    n, obs_dim, h, a, B, T = 3, 6, 8, 5, 4, 6
    g = torch.Generator().manual_seed(7)
    obs = torch.randn(T + 1, B * n, obs_dim, generator=g)
    act = torch.randint(0, a, (T, B * n, 1), generator=g)
    rew = torch.rand(T, B, generator=g)
    lens = torch.randint(T // 2, T + 1, (B,), generator=g)
    mask = (torch.arange(T)[:, None] < lens[None, :]).float()
    torch.manual_seed(0)
    net = Net(n, obs_dim, h, a); target = Net(n, obs_dim, h, a); target.load_state_dict(net.state_dict())
    for p in target.parameters(): p.requires_grad_(False)
    opt = torch.optim.Adam(net.parameters(), lr=5e-4)
    out = {f"init.{k}": v.detach().clone() for k, v in net.state_dict().items()}
    update, grads = make_update(net, target, opt, obs, act, rew, mask, n)
    losses, norms = [], []
    for i in range(3):
        l, nm = update(); losses.append(l); norms.append(nm)
        if i == 0:
            out.update({f"grad.{k}": v for k, v in grads.items()})
    out.update({f"after.{k}": v.detach().clone() for k, v in net.state_dict().items()})
    out.update({"batch.obs": obs, "batch.actions": act.reshape(T, B * n).long(), "batch.rewards": rew,
                "batch.mask": mask, "losses": torch.tensor(losses), "grad_norms": torch.tensor(norms),
                "dims": torch.tensor([n, obs_dim, h, a, B, T]).long()})
    save_file({k: v.contiguous() for k, v in out.items()}, path)
    print(f"wrote {path}: losses {losses} grad norms {norms}")


def check(d):
    w = load_file(f"{d}/weights.safetensors"); bt = load_file(f"{d}/batch.safetensors")
    res = load_file(f"{d}/result.safetensors")
    obs, act, rew, mask = bt["obs"], bt["actions"], bt["rewards"], bt["mask"]
    T, B = rew.shape
    obs_dim = obs.shape[2]; h = w["agent.cell.weight_hh"].shape[1]; a = w["agent.q.weight"].shape[0]
    n = obs.shape[1] // B
    net = Net(n, obs_dim, h, a); net.load_state_dict(w)
    target = Net(n, obs_dim, h, a); target.load_state_dict(w)
    for p in target.parameters(): p.requires_grad_(False)
    opt = torch.optim.Adam(net.parameters(), lr=5e-4)
    update, grads = make_update(net, target, opt, obs, act.reshape(T, B * n, 1), rew, mask, n)
    loss, norm = update()
    ok = True

    def rel(x, y):
        return ((x - y).abs().max() / y.abs().max().clamp_min(1e-12)).item()

    print(f"loss: torch {loss:.7g} pgl-nn {res['loss'].item():.7g}; grad norm: torch {norm:.7g} pgl-nn {res['grad_norm'].item():.7g}")
    ok &= abs(loss - res["loss"].item()) <= 1e-4 * max(1.0, abs(loss))
    for k, p in net.named_parameters():
        eg, ea = rel(res[f"grad.{k}"], grads[k]), (res[f"after.{k}"] - p.detach()).abs().max().item()
        print(f"  {k:24s} grad rel.err {eg:.2e}   weights after step max abs diff {ea:.2e}")
        # Adam's first step is ~lr * g / |g|: where |g| is near eps (1e-8) a rounding-level gradient
        # difference moves the step, so the after-step weights are judged against 1% of lr.
        ok &= eg < 1e-3 and ea < 0.01 * 5e-4
    print("PARITY OK" if ok else "PARITY MISMATCH")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    {"make": make, "check": check}[sys.argv[1]](sys.argv[2])
