import json, glob, numpy as np, coahrs, sys
from coahrs.io import read_broad, example_recording
from coahrs.metrics import error_summary
print(coahrs.__file__, file=sys.stderr)
out={}
r=example_recording()
q=coahrs.estimate(r.gyr,r.acc,r.mag,rate_hz=r.rate_hz,frame="ENU", variant="paper")
q6=coahrs.estimate(r.gyr,r.acc,None,rate_hz=r.rate_hz,frame="NED", variant="paper")
idx=[0,1,10,100,1000,5000,len(r)-1]
out["excerpt"]={"idx":idx,"quat9":q[idx].tolist(),"quat6_ned":q6[idx].tolist(),"summary":error_summary(q,r.reference,r.mask).as_dict(),
  "sha_note":"", "sum9": float(np.sum(q*np.arange(1,5))), "sum6": float(np.sum(q6*np.arange(1,5)))}
out["broad"]={}
for f in sorted(glob.glob('/work/shared/data/broad/*.hdf5')):
    rr=read_broad(f); qq=coahrs.estimate(rr.gyr,rr.acc,rr.mag,rate_hz=rr.rate_hz,frame="ENU", variant="paper")
    out["broad"][rr.name]=error_summary(qq,rr.reference,rr.mask).as_dict()
json.dump(out,open(sys.argv[1],'w'),indent=1)
