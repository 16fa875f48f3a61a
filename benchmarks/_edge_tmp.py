import sys, numpy as np
from pathlib import Path
from scipy.ndimage import distance_transform_edt
from foot.io.exr import read_maps
for run in sys.argv[1:]:
    d = Path(run); D=[]; E=[]; Z=[]; T=[]
    for p in sorted((d/'pred').glob('*.exr')):
        pr = read_maps(p); orc = read_maps(d/'oracle'/p.name)
        om = (orc['mask'] > 0.5).squeeze()
        m = om & (pr['mask'] > 0.5).squeeze()
        dist = distance_transform_edt(om)
        D.append(dist[m]); e = pr['toc'][m] - orc['toc'][m]; E.append(e); Z.append(e / pr['toc_std'][m]); T.append(orc['toc'][m])
    D=np.concatenate(D); E=np.concatenate(E); Z=np.concatenate(Z); T=np.concatenate(T)
    print(run)
    for a,b in [(0,3),(3,6),(6,12),(12,25),(25,999)]:
        s=(D>=a)&(D<b)
        ext = s & (T[:,1] > 0.7)
        print(f'  dist {a}-{b}px n={s.sum()//1000}k |e| y {np.median(abs(E[s,1])):.3f} z {np.median(abs(E[s,2])):.3f}  bias(y>0.7) {E[ext,1].mean():+.3f}  within1sig y {np.mean(abs(Z[s,1])<1):.2f} z {np.mean(abs(Z[s,2])<1):.2f}')
