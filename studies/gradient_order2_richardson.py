"""Richardson check of d max|z| / dθ for the Table 1 biped (issue 14; see the note in
benchmarks/results/gradient_order2.json): finite differences of max |z| of cycles re-solved
from the default guess at steps h = 1e-4 … 1e-7, to compare with the implicit (order-2)
derivatives that ``bench_gradient.py --order2`` records.  Central differences, except d_hip
(at the lower end of its range, 0): one-sided, second order.  Prints one line per step."""
import numpy as np

from jaxgait import gait
from jaxgait import running as R

B = R.default_params()
m = R.running_model(B)
hs = [1e-4, 1e-5, 1e-6, 1e-7]
for name in ("w", "K_hip", "m_T", "d_hip", "theta_ct"):
    one_sided = name == "d_hip"
    v0 = 0.45 if name == "theta_ct" else float(getattr(B, name))
    offsets = [(0.0, s * h) for h in hs for s in ((1, 2) if one_sided else (1, -1))]
    vals = np.array([v0 + o for _, o in offsets])
    if name == "theta_ct":
        P, theta = R.RunningParams.create(K_leg=np.full(len(vals), float(B.K_leg))), vals
    else:
        P, theta = R.RunningParams.create(**{name: vals}), np.full(len(vals), 0.45)
    sol = gait.find_cycle(m, P, theta, driver="while", progress=False)
    z = np.asarray(sol.modes.max_magnitude)
    z0 = None
    if one_sided:
        s0 = gait.find_cycle(m, R.RunningParams.create(K_leg=np.full(1, float(B.K_leg))),
                             np.full(1, 0.45), driver="while", progress=False)
        z0 = float(np.asarray(s0.modes.max_magnitude)[0])
    for k, h in enumerate(hs):
        a, b = z[2 * k], z[2 * k + 1]
        fd = (-3 * z0 + 4 * a - b) / (2 * h) if one_sided else (a - b) / (2 * h)
        print(name, h, fd, np.asarray(sol.status)[2 * k:2 * k + 2], flush=True)
