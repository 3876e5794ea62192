# Import circles among the library modules (top-level modules, io::* one by one; cli and
# test modules left out): prints each strongly connected component of `crate::` uses.
#   python3 benches/import_circles.py   (from the repository root)
import os,re,sys
root='src'
def mod_of(path):
    rel=os.path.relpath(path,root)[:-3].split('/')
    if rel[-1]=='mod': rel=rel[:-1]
    if rel[0] in('lib','main','cli'): return None
    if rel[0]=='io' and len(rel)>1: return 'io::'+rel[1]
    return rel[0]
g={}
for d,_,fs in os.walk(root):
    for f in fs:
        if not f.endswith('.rs'): continue
        p=os.path.join(d,f); m=mod_of(p)
        if not m: continue
        src=open(p).read()
        # drop tests modules
        i=src.find('#[cfg(test)]')
        if i>=0: src=src[:i]
        src=re.sub(r'//.*','',src)
        for t in re.findall(r'crate::(\w+)(?:::(\w+))?',src)+[(a,b) for a,b in re.findall(r'super::(\w+)(?:::(\w+))?',src) if False]:
            a,b=t
            n='io::'+b if a=='io' and b else a
            if n!=m and not (m.startswith(n+'::')): g.setdefault(m,set()).add(n)
        # use crate::{a, b::c}
        for grp in re.findall(r'crate::\{([^}]*)\}',src):
            for a in re.findall(r'(?:^|,)\s*(\w+)',grp):
                if a!=m and a not in('self',): g.setdefault(m,set()).add(a)
# tarjan
idx={};low={};st=[];on=set();out=[];c=[0]
def sc(v):
    idx[v]=low[v]=c[0];c[0]+=1;st.append(v);on.add(v)
    for w in g.get(v,()):
        if w not in idx: sc(w);low[v]=min(low[v],low[w])
        elif w in on: low[v]=min(low[v],idx[w])
    if low[v]==idx[v]:
        comp=[]
        while True:
            w=st.pop();on.discard(w);comp.append(w)
            if w==v:break
        if len(comp)>1: out.append(comp)
sys.setrecursionlimit(10000)
for v in list(g):
    if v not in idx: sc(v)
for comp in out:
    print('circle:',sorted(comp))
    for a in comp:
        print('  ',a,'->',sorted(x for x in g.get(a,()) if x in comp))
print(len(out),'circles')
