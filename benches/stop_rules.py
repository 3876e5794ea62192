#!/usr/bin/env python3
"""Post-hoc analysis of `cargo bench --bench pack_benchmark -- --no-settle --max N --trace-deep K` output:
deep phi over the run, its slopes, and where stop rules on the bulk, deep and upper-bulk
windows with windows of W iterations would fire (reports/engine-fig7.md, "Deep phi over
long runs"). Usage: python3 benches/stop_rules.py TRACE.out"""
import sys, re

def load(path):
    rows = []
    for line in open(path):
        if not line.startswith("deep it"):
            continue
        t = line.split()
        d = {"it": int(t[2])}
        for k in ("bulk", "deep", "lower", "upper", "top", "h"):
            d[k] = float(t[t.index(k, 3) + 1])
        d["slabs"] = t[t.index("slabs") + 1:]
        rows.append(d)
    return rows

def at(rows, it):
    for r in rows:
        if r["it"] == it:
            return r
    return None

def rule(rows, key, n, tol=5e-4, start=0, key2=None, tol2=None):
    """First trace index where the means of the last two runs of n trace points of
    `key` differ by < tol relative (and of key2 by < tol2 if given)."""
    out = []
    for i in range(2 * n - 1, len(rows)):
        if rows[i]["it"] < start:
            continue
        a = rows[i - 2 * n + 1:i - n + 1]
        b = rows[i - n + 1:i + 1]
        def rel(k):
            ma = sum(r[k] for r in a) / n
            mb = sum(r[k] for r in b) / n
            return abs(mb - ma) / abs(ma)
        ok = rel(key) < tol and (key2 is None or rel(key2) < tol2)
        if ok:
            out.append(i)
    return out

if __name__ == "__main__":
    for path in sys.argv[1:]:
        rows = load(path)
        K = rows[1]["it"] - rows[0]["it"]
        print(f"== {path} (trace every {K})")
        print("it      bulk    deep    lower   upper   top  h")
        for line in open(path):
            if line.startswith("settled:"):
                print(line.strip())
        for it in (2500, 4000, 5000, 5500, 6000, 8000, 10000, 12000, 14000, 16000, 20000, 24000, 28000, 32000, 36000, 40000):
            r = at(rows, it)
            if r:
                print(f"{it:6d}  {r['bulk']:.4f}  {r['deep']:.4f}  {r['lower']:.4f}  {r['upper']:.4f}  {int(r['top'])}  {r['h']:.1f}")
        def slope(a, b):
            pts = [(r["it"], r["deep"]) for r in rows if a <= r["it"] <= b]
            if len(pts) < 3:
                return None
            n = len(pts); mx = sum(p[0] for p in pts) / n; my = sum(p[1] for p in pts) / n
            return 1000 * sum((p[0]-mx)*(p[1]-my) for p in pts) / sum((p[0]-mx)**2 for p in pts)
        last = rows[-1]["it"]
        for a in range(4000, last, 4000):
            s = slope(a, a + 4000)
            if s is not None:
                print(f"deep phi slope (least squares) over {a}-{a+4000}: {s*1e4:+.1f}e-4 per 1000 it")
        print("block means of deep phi (and upper half of bulk) over 4000 iterations:")
        for a in range(4000, last, 4000):
            pts = [r for r in rows if a < r["it"] <= a + 4000]
            if pts:
                print(f"  ({a:5d}, {a+4000:5d}]: deep {sum(r['deep'] for r in pts)/len(pts):.4f}  upper {sum(r['upper'] for r in pts)/len(pts):.4f}  bulk {sum(r['bulk'] for r in pts)/len(pts):.4f}")
        # scatter of the trace points about a local straight line (blocks of 2000 it)
        res = []
        for a in range(6000, last, 2000):
            pts = [(r["it"], r["deep"]) for r in rows if a < r["it"] <= a + 2000]
            if len(pts) < 4:
                continue
            n = len(pts); mx = sum(p[0] for p in pts)/n; my = sum(p[1] for p in pts)/n
            b = sum((p[0]-mx)*(p[1]-my) for p in pts)/sum((p[0]-mx)**2 for p in pts)
            res += [p[1] - (my + b*(p[0]-mx)) for p in pts]
        if res:
            sd = (sum(x*x for x in res)/len(res))**0.5
            print(f"scatter of deep phi trace points about local linear trends (2000-it blocks from 6000): sd {sd:.5f}")
        first = next((r["it"] for r in rows if r["deep"] >= 0.615), None)
        # first iteration from which every later trace point is >= 0.615
        stay = None
        for i in range(len(rows)):
            if all(r["deep"] >= 0.615 for r in rows[i:]):
                stay = rows[i]["it"]
                break
        print(f"deep >= 0.615: first at {first}, at every trace point from {stay} on")
        for W in (500, 1000, 2000, 4000):
            n = W // K
            if n < 1:
                continue
            for key, key2, tol2, name in (("deep", None, None, "deep phi"),
                                          ("upper", None, None, "upper half of bulk"),
                                          ("bulk", "h", 1e-3, "bulk phi + h (current rule)")):
                f0 = rule(rows, key, n, key2=key2, tol2=tol2, start=0)
                if f0 and rows[f0[0]]["it"] < 2500:
                    print(f"   (checked from the start, {name} W={W} fires at {rows[f0[0]]['it']}, before the bed forms)")
                fires = rule(rows, key, n, key2=key2, tol2=tol2, start=2500)
                if fires:
                    i = fires[0]
                    r = rows[i]
                    print(f"W={W:5d} ({n} pts) {name:28s}: fires first at {r['it']:6d} (bulk {r['bulk']:.4f}, deep {r['deep']:.4f}, upper {r['upper']:.4f}); fires at {len(fires)} of {len(rows) - 2*n + 1} trace points")
                else:
                    print(f"W={W:5d} ({n} pts) {name:28s}: never fires")
        print("slabs (18 voxels from the floor; /n = length of a short last slab):")
        for it in sorted(set((5500, 8000, 12000, 16000, 24000, 32000, last))):
            r = at(rows, it)
            if r:
                print(f"{it:6d}: " + " ".join(r["slabs"]))
        print()
