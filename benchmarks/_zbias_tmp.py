import sys, numpy as np
from pathlib import Path
from foot.io.exr import read_maps
for run in sys.argv[1:]:
    d = Path(run)
    T = []; E = []
    for p in sorted((d/'pred').glob('*.exr')):
        pr = read_maps(p); orc = read_maps(d/'oracle'/p.name)
        m = (orc['mask'] > 0.5).squeeze() & (pr['mask'] > 0.5).squeeze()
        T.append(orc['toc'][m]); E.append(pr['toc'][m] - orc['toc'][m])
    T = np.concatenate(T); E = np.concatenate(E)
    print(run)
    for ax in range(3):
        t, e = T[:, ax], E[:, ax]
        edges = np.linspace(t.min(), t.max(), 6)
        row = []
        for a, b in zip(edges[:-1], edges[1:]):
            s = (t >= a) & (t <= b)
            row.append(f'{a:.2f}-{b:.2f}:{e[s].mean():+.3f}(n{s.sum()//1000}k)')
        print('  axis', 'xyz'[ax], ' '.join(row))
