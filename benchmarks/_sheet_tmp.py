import sys, numpy as np
from pathlib import Path
from PIL import Image, ImageDraw
from foot.io.exr import read_maps
from reconstruct.poses.sheet import find_sheet
run = Path(sys.argv[1]); out = Path(sys.argv[2]); out.mkdir(parents=True, exist_ok=True)
tiles = []
for p in sorted((run/'rgb').glob('*')):
    rgb = np.asarray(Image.open(p).convert('RGB'))
    f = run/'pred'/(p.stem+'.exr')

    pr = read_maps(f)
    foot = pr['mask'].squeeze() > 0.5; paper = pr['paper'].squeeze() > 0.5
    s = find_sheet(rgb, foot=foot, paper=paper)
    im = Image.fromarray(rgb).convert('RGB'); d = ImageDraw.Draw(im)
    ov = np.zeros_like(rgb); ov[foot] = (255, 0, 0); ov[paper] = (0, 0, 255)
    im = Image.blend(im, Image.fromarray(ov), 0.25); d = ImageDraw.Draw(im)
    if s is not None:
        q = s.quad
        for i in range(4):
            d.line([tuple(q[i]), tuple(q[(i+1)%4])], fill=(0,255,0) if s.edges[i] is not None else (255,255,0), width=3)
    d.text((5,5), p.stem + (' none' if s is None else f' seen {s.seen}'), fill=(255,255,0))
    tiles.append(im.resize((im.width//2, im.height//2)))
W = tiles[0].width; H = tiles[0].height; n = len(tiles); cols = 6; rows = (n+cols-1)//cols
g = Image.new('RGB', (W*cols, H*rows))
for i, t in enumerate(tiles): g.paste(t, ((i%cols)*W, (i//cols)*H))
g.save(out/(run.name+'.png'))
