"""The pile on YADE: run inside ``yade -jN -n -x yade_script.py IN.npz OUT.json WARMUP STEPS``
(written by ``yade_peer.prepare``; YADE's own Python, numpy only).

Disks are spheres in the plane z = Z/2 with ``blockedDOFs = 'zXY'`` and the diskpile masses
and I = m r^2 / 2 set on their states. The law is ``ViscElMat`` with explicit kn, ks, cn,
cs (``Ip2_ViscElMat_ViscElMat_ViscElPhys`` combines two materials in series, so each
material holds twice the pair value; the base has the same material, so it gets the same
pair values) and ``Law2_ScGeom_ViscElPhys_Basic``; ``NewtonIntegrator(damping=0)``.
YADE's periodic cell is periodic in x, y and z: the cell is tall (3x the pile) and a few
diameters thick, and the base is a fixed box 1000x wider and deeper than the cell
(``allowBiggerThanPeriod``; an infinite ``Wall`` hangs the periodic collider), its top
face inside the cell at y0 = 4 r_max (the pile shifted up by y0). The collider sorts along
y (``sortAxis=1``): sorting along x found only the base contacts of disks whose bounds
straddle an end of the box's bound (1 of 25). A first
step at dt = 0 creates the contacts; their elastic shear forces are then set to the
diskpile springs, so YADE starts from the same pile at rest.
"""

# ruff: noqa: F821 -- O, Vector3 and the engine classes are builtins of the yade interpreter
import json
import sys
import time

import numpy as np
from yade import utils

src, dst, warmup, steps = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
z = np.load(src)
pos, radius, mass = z["pos"], z["radius"], z["mass"]
width, skin = float(z["width"]), float(z["skin"])
rmax = float(radius.max())
depth = 6 * rmax
O.periodic = True
y0 = 4 * rmax  # the base, shifted up into the cell
O.cell.setBox(width, y0 + 3 * float(np.max(pos[:, 1] + radius)), depth)
mat = O.materials.append(ViscElMat(kn=2 * float(z["kn"]), ks=2 * float(z["kt"]),
                                   cn=2 * float(z["eta_n"]), cs=2 * float(z["eta_t"]),
                                   frictionAngle=float(np.arctan(z["mu"])), density=1.0))
base = O.bodies.append(utils.box(center=(width / 2, y0 - rmax, depth / 2),
                                 extents=(1000 * width, rmax, 1000 * depth), fixed=True,
                                 material=mat))
first = len(O.bodies)
for (x, y), r, m in zip(pos, radius, mass):
    b = utils.sphere((float(x), y0 + float(y), depth / 2), float(r), material=mat)
    b.state.mass = float(m)
    b.state.inertia = (0.5 * m * r * r,) * 3
    b.state.blockedDOFs = "zXY"
    O.bodies.append(b)
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()], verletDist=skin / 2,
                          allowBiggerThanPeriod=True, sortAxis=1),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                    [Ip2_ViscElMat_ViscElMat_ViscElPhys()], [Law2_ScGeom_ViscElPhys_Basic()]),
    NewtonIntegrator(damping=0, gravity=(0, -float(z["g"]), 0)),
]
O.dt = 0.0
O.run(1, True)
# the tangential force on the second body of each contact, from the diskpile springs
shear = {(int(i), int(j)): (fx, fy) for i, j, fx, fy in zip(z["ci"], z["cj"], z["cfx"],
                                                             z["cfy"])}
base_shear = dict(zip(z["bi"].tolist(), z["bfx"].tolist()))
missing = 0
for it in O.interactions:
    if not it.isReal:
        continue
    a, b = it.id1 - first, it.id2 - first
    if it.id1 == base or it.id2 == base:
        k = b if it.id1 == base else a
        fx = base_shear.get(k)
        f = None if fx is None else (fx if it.id1 == base else -fx, 0.0)
    else:
        f = shear.get((min(a, b), max(a, b)))
        if f is not None and a > b:
            f = (-f[0], -f[1])
    if f is None:
        missing += 1
        continue
    it.phys.shearForce = Vector3(f[0], f[1], 0.0)
O.dt = float(z["dt"])
O.run(warmup, True)
real = sum(1 for it in O.interactions if it.isReal)
check = {"contacts": real, "base": -O.forces.f(base)[1], "weight": float(mass.sum() * z["g"]),
         "missing_springs": missing, "threads": O.numThreads}
t0 = time.perf_counter()
O.run(steps, True)
check["wall"] = time.perf_counter() - t0
with open(dst, "w") as f:
    json.dump(check, f)
