import numpy as np
from jaxgait import running as R, gait
B = R.default_params()
m = R.running_model(B)
hs = [1e-4, 1e-5, 1e-6, 1e-7]
for name in ("w", "K_hip"):
    v0 = float(getattr(B, name))
    vals = np.array([v0 + s * h for h in hs for s in (1, -1)])
    P = R.RunningParams.create(**{name: vals})
    sol = gait.find_cycle(m, P, np.full(len(vals), 0.45), driver="while", progress=False)
    z = np.asarray(sol.modes.max_magnitude)
    ev = np.asarray(sol.modes.eigenvalues)
    for k, h in enumerate(hs):
        print(name, h, (z[2*k] - z[2*k+1]) / (2*h), np.round(ev[2*k][np.argsort(-np.abs(ev[2*k]))][:2], 5), np.asarray(sol.status)[2*k:2*k+2])
