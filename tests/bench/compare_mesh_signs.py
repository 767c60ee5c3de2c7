#!/usr/bin/python3
"""Sign disagreements between two level-set .vdb files of one binary PLY mesh, judged
against the exact generalized winding number (numpy, every triangle; independent of dmap).
Usage: /usr/bin/python3 tests/bench/compare_mesh_signs.py A.vdb B.vdb MESH.ply
"""
import sys, numpy as np, pyopenvdb as vdb
def load(path):
    g = vdb.read(path, vdb.readAllGridMetadata(path)[0].name)
    return g, {it.min: it.value for it in g.citerOnValues() if it.count == 1}
def ply(path):
    data = open(path,'rb').read(); h = data.index(b'end_header\n') + 11
    hdr = data[:h].decode().split('\n')
    nv = int([l for l in hdr if l.startswith('element vertex')][0].split()[-1])
    nf = int([l for l in hdr if l.startswith('element face')][0].split()[-1])
    v = np.frombuffer(data, dtype='<f4', count=nv*3, offset=h).reshape(-1,3).astype(np.float64)
    f = np.frombuffer(data, dtype=np.dtype([('n','u1'),('i','<i4',3)]), count=nf, offset=h+nv*12)['i']
    return v, f
ga, a = load(sys.argv[1]); gb, b = load(sys.argv[2]); V, F = ply(sys.argv[3])
vs = ga.transform.voxelSize()[0]
dis = [k for k in a.keys() & b.keys() if (a[k] < 0) != (b[k] < 0)]
A, B, C = V[F[:,0]], V[F[:,1]], V[F[:,2]]
def wind(q):
    a, b, c = A - q, B - q, C - q
    la, lb, lc = [np.linalg.norm(x, axis=1) for x in (a, b, c)]
    det = np.einsum('ij,ij->i', a, np.cross(b, c))
    den = la*lb*lc + np.einsum('ij,ij->i', a, b)*lc + np.einsum('ij,ij->i', b, c)*la + np.einsum('ij,ij->i', c, a)*lb
    return np.arctan2(det, den).sum() / (2*np.pi)
okA = okB = 0
for k in dis:
    w = wind(np.array(k, dtype=np.float64) * vs)
    okA += (a[k] < 0) == (w > 0.5); okB += (b[k] < 0) == (w > 0.5)
print("%d disagreements; A right on %d, B right on %d; |A| max %.3g voxel" % (len(dis), okA, okB, max(abs(a[k]) for k in dis)/vs if dis else 0))
