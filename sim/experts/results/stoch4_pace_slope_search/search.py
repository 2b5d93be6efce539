#!/usr/bin/env python3
# The random search behind the Stoch 4 uphill pace retune of 2026-12-25 (sim/experts/README.md):
# perturbs 2-5 of the override's parameters around `base` (the override as it was before the
# retune; the built-in one is now chosen_c031.txtpb's), runs `morphd eval
# --controller expert` on each candidate (two at a time, one worker each) and scores it on
# survival, |vx error| and gait match over N seeds x DUR s from SEED0 (40 x 6 s from 6000: 12 of
# them have static friction under 0.55). Usage, in a scratch folder:
#   MORPHD=build/bin/morphd python3 search.py RNG_SEED CANDIDATES   -> res_RNG_SEED.json
# The candidates' figures are printed as they finish; the JSON lists them best first
# (score, tag, survived, mean error, match, parameters).
import json, random, subprocess, sys, os, concurrent.futures as cf
M=os.environ.get('MORPHD','build/bin/morphd')
base=dict(frequency=5.26, slope_shift=1.47, swing_height=0.10, roll_rate_gain=0.039, foothold_gain=0.067,
          height=1.0, stance_width=0.5, pitch_rate_gain=0.0, velocity_integral_gain=2.0, pitch_offset=0.0,
          lead=0.02, touchdown_depth=0.0, push=0.0)
SEED0=int(os.environ.get('SEED0','6000')); N=int(os.environ.get('N','40')); DUR=os.environ.get('DUR','6')
def cfg_text(p):
    ps=' '.join(f'{k}: {v:.5g}' for k,v in p.items())
    return 'overrides { robot: "stoch4" gait: "pace" terrain: "slope" params { '+ps+' } }\n'
def run(tag,p):
    open(f'{tag}.txtpb','w').write(cfg_text(p))
    subprocess.run([M,'eval','--controller','expert','--robots','stoch4','--gaits','pace','--cases','slope',
        '--seeds',str(N),'--duration',DUR,'--seed',str(SEED0),'--workers','1','--expert_config',f'{tag}.txtpb','--json',f'{tag}.json'],
        stdout=subprocess.DEVNULL,stderr=subprocess.DEVNULL)
    try: c=json.load(open(f'{tag}.json'))['cells'][0]
    except Exception as e: return tag,p,None
    return tag,p,c
def perturb(p,rng):
    q=dict(p)
    keys=rng.sample(list(q),rng.randint(2,5))
    for k in keys:
        if k in ('pitch_rate_gain','pitch_offset','touchdown_depth','push'):
            span={'pitch_rate_gain':0.02,'pitch_offset':0.05,'touchdown_depth':0.03,'push':0.04}[k]
            q[k]=max(0.0 if k!='pitch_offset' else -0.1, q[k]+rng.uniform(-span,span))
        elif k=='frequency':
            q[k]=rng.choice([4.16666667,4.5454545,5.0,5.5555556,6.25])  # whole ticks per cycle
        else:
            q[k]=q[k]*rng.uniform(0.7,1.35)
    q['height']=min(q['height'],1.0); q['stance_width']=min(q['stance_width'],1.0)  # no taller, no wider
    return q
if __name__=='__main__':
    rng=random.Random(int(sys.argv[1]) if len(sys.argv)>1 else 1)
    K=int(sys.argv[2]) if len(sys.argv)>2 else 20
    cands=[('base',base)]+[(f'c{i:03d}',perturb(base,rng)) for i in range(K)]
    res=[]
    with cf.ThreadPoolExecutor(2) as ex:
        for tag,p,c in ex.map(lambda a: run(*a), cands):
            if c is None: print(tag,'failed'); continue
            s=c['survived']; e=c['mean_error']; m=c['gait_match']
            score=s - 5*abs(e) + 2*m
            res.append((score,tag,s,e,m,p)); print(f'{tag} surv {s}/{c["seeds"]} err {e:+.3f} match {m:.3f} score {score:.2f}',flush=True)
    res.sort(key=lambda r:-r[0])
    json.dump(res,open(f'res_{sys.argv[1] if len(sys.argv)>1 else 1}.json','w'),indent=1)
    for r in res[:5]: print(r)
