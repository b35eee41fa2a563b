# TEMPORARY STUB (lead's, not committed): replaced by the helper's lic3d.slabs
from dataclasses import dataclass
import numpy as np


@dataclass(frozen=True, eq=False)
class SlabStack:
    w0: float
    w1: float
    count: int
    axis: object
    schedule: object

    @classmethod
    def of(cls, view):
        lo, hi = view.box
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        w = (corners - view.focal) @ view.forward
        w0 = max(w.min(), -view.eye_distance)
        w1 = w.max()
        sch = view.schedule
        axis = sch.along(view.forward[None], np.array([-view.eye_distance]), np.array([w0]), np.array([w1]))
        k = int(sch.count(np.array([w0]), np.array([w1]), np.array([0.0]), axis)[0]) if w1 >= w0 else 0
        return cls(w0, w1, k, axis, sch)

    def polygons(self, view, width, height):
        quad = np.array([[-1, -1], [1, -1], [1, 1], [-1, -1], [1, 1], [-1, 1]], np.float32)
        v = np.tile(quad, (self.count, 1))
        return v, np.arange(self.count) * 6, np.full(self.count, 6)

    def axis_uniforms(self):
        if self.axis is None:
            return dict(w0=self.w0, w1=self.w1, step=self.schedule.step, a=0.0, kb=1e30, t_s=self.w0, tau_s=1.0, cap=1.0, kc=1e30, t_c=self.w0)
        a = self.axis
        f = lambda x: float(min(x[0], 1e30))
        return dict(w0=self.w0, w1=self.w1, step=f(a.step), a=f(a.a), kb=f(a.kb), t_s=f(a.t_s), tau_s=f(a.tau_s), cap=f(a.cap), kc=f(a.kc), t_c=f(a.t_c))
