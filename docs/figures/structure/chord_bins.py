# Post-processing of a structure summary.json: ℰ and slope over the bins that contain a chord
# 2R sin(πm/N) of the reference ring (bins with no chord hold only strongly deformed pairs).
import json, math, sys
d = json.load(open(sys.argv[1])); r = d['result']; c = r['config']
R, N, B = c['radius'], c['n_bots'], c['bins']
lo = 0.9 * 2 * math.pi * R / N; hi = 2 * R * 1.001
edges = [lo * (hi / lo) ** (i / B) for i in range(B + 1)]
chords = [2 * R * math.sin(math.pi * m / N) for m in range(1, N // 2 + 1)]
centre = lambda i: math.sqrt(edges[i] * edges[i + 1])
ok = {round(centre(i), 9) for i in range(B) if any(edges[i] <= x < edges[i + 1] for x in chords)}
def err(p):
    cc = [s * rr ** (-2 / 3) for rr, s in p]; m = sum(cc) / len(cc)
    return sum((1 - v / m) ** 2 for v in cc) / len(cc)
def slope(p):
    x = [math.log(a) for a, b in p]; y = [math.log(b) for a, b in p]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)
print('bins without a chord:', [round(centre(i), 4) for i in range(B) if round(centre(i), 9) not in ok])
print('eulerian (chord bins): slope %.3f E %.4f' % (slope([q for q in r['eulerian'] if round(q[0], 9) in ok]), err([q for q in r['eulerian'] if round(q[0], 9) in ok])))
for g in c['gammas']:
    row = []
    for cell in r['cells']:
        if cell['gamma'] != g: continue
        p = [q for q in cell['forces'] if round(q[0], 9) in ok]
        row.append((cell['abs_h_x'], round(err(p), 4), round(slope(p), 3)))
    print('gamma', g, row)
