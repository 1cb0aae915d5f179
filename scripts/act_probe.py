"""Which change lets ACT (cpu preset) learn beyond the mean chunk on the car door? Short runs.

Usage: .venv/bin/python scripts/act_probe.py STEPS base,mse,lr1e-5,beta1
Each variant trains ACT from the same seed for STEPS batches of 8 on the car door's 108-demo set
(`study policies` builds it under runs/studies-cpu-hardware) and prints the z = 0 chunk's val MSE
beside the mean chunk's, and the spread of its predictions over the batch (0: it ignores the
observation). The log of 2026-12-18, before ACT standardised its actions, is in
docs/results/policies/act_unstandardised/act_probe.log.
"""
import dataclasses, sys, time, torch, numpy as np
torch.set_num_threads(1)
from connector_bc.data.augment import AugmentConfig
from connector_bc.data.dataset import DemoDataset, SamplerConfig
from connector_bc.data.store import DemoStore
from connector_bc.policy.presets import get_preset
from connector_bc.policy.runtime import BCPolicy
from connector_bc.training.trainer import _collate
import connector_bc.policy.act as act_mod

data = "runs/studies-cpu-hardware/datasets/car_door-car_door-3x6x6-96px-ecd3cff3.zarr"
steps = int(sys.argv[1]); variants = sys.argv[2].split(",")
store = DemoStore.open(data, mode="r")
base = get_preset("cpu", kind="act")
s = SamplerConfig(history=base.history, horizon=base.horizon, episode_end="pad", augment=AugmentConfig(enabled=True), seed=0)
tr = DemoDataset(store, "train", s); va = DemoDataset(store, "val", SamplerConfig(history=base.history, horizon=base.horizon, episode_end="pad"), stats=tr.stats)
vb = _collate([va[i] for i in np.linspace(0, len(va) - 1, 384).astype(int)])
mm = vb["action.mask"][..., None]
mse = lambda p: float((((p - vb["action"]) ** 2) * mm).sum() / (mm.sum() * 6))
mean = _collate([tr[i] for i in np.linspace(0, len(tr) - 1, 2048).astype(int)])["action"].mean(0, keepdim=True)
print(f"mean-chunk predictor val mse {mse(mean.expand_as(vb['action'])):.5f}", flush=True)
real_loss = act_mod.ACTNetwork.training_loss
def mse_loss(self, images, wrench, target, action_mask):
    w, img = self._observation(images, wrench)
    mu, logvar = self.posterior(w, img, target, action_mask)
    z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
    pred = self._decode(z, w, img)
    m = action_mask[..., None].float()
    kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
    return (((pred - target) ** 2) * m).sum() / (m.sum() * 6) + self.config.act.kl_weight * kl, {}
for v in variants:
    cfg = base; lr = cfg.lr
    act_mod.ACTNetwork.training_loss = real_loss
    if v.startswith("lr"): lr = float(v[2:])
    if v == "mse": act_mod.ACTNetwork.training_loss = mse_loss
    if v == "nodrop": cfg = dataclasses.replace(cfg, act=dataclasses.replace(cfg.act, dropout=0.0))
    if v.startswith("beta"): cfg = dataclasses.replace(cfg, act=dataclasses.replace(cfg.act, kl_weight=float(v[4:])))
    torch.manual_seed(0)
    pol = BCPolicy(cfg, tr.stats)
    opt = torch.optim.Adam(pol.network.parameters(), lr=lr)
    order = torch.randperm(len(tr), generator=torch.Generator().manual_seed(0))
    t0 = time.time()
    for i in range(steps):
        idx = order[(i * 8) % len(order):(i * 8) % len(order) + 8]
        b = _collate([tr[int(j)] for j in idx])
        loss, _ = pol(b)
        loss_value = float(loss.detach())
        opt.zero_grad(); loss.backward(); opt.step()
        if (i + 1) % (steps // 3) == 0:
            pol.eval()
            with torch.no_grad():
                images, wrench = pol._inputs(vb); p = pol.network(images, wrench)
            pol.train()
            print(f"{v}: step {i+1} train loss {loss_value:.4f} val mse z=0 {mse(p):.5f} spread {float(p.std(0).mean()):.4f} ({time.time()-t0:.0f} s)", flush=True)
