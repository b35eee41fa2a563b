"""NumPy/SciPy reference of the LIC probe and the ray caster, in float64.

The same definitions as the GLSL code (``shaders/lic.glsl``, ``shaders/raycast.frag``), written
for clarity, not speed: use it on small inputs to check the GPU and to measure its error. It
reads every derived parameter from :mod:`lic3d.derived`, as the GPU passes do:
:mod:`.lic` holds the LIC (probe, trace), :mod:`.raycast` the ray caster (render).

LIC definition
--------------
For a point r (world units) with the field's box-local position ``x = (r - origin) / unit``
(``unit = field.length_unit``; every length below in that unit)::

    rho(r) = sum_{j in taken} w_j N(p_j) / sum_{j in taken} w_j,     p_0 = x,

where ``w_j`` (j = -n..n) are :func:`lic3d.kernels.weights` and ``p_j`` for ``j > 0`` (``j < 0``)
are the points reached by ``|j|`` integrator steps of length ``h = lic_step`` along (against)
the unit direction ``normalize(v(p))`` of the trilinearly interpolated field. A direction stops
at the first point whose speed is at most ``MIN_SPEED * vmax``, before a step one of whose
stages (midpoint, RK4) has no flow, or where the next point leaves the domain box (or, with
``obstacles="flow-stops"`` or ``"show"``, lies in the solid: :mod:`lic3d.obstacles`); the samples
taken are those before the stop (p_0 always, provided x is inside the
domain; outside it rho is N(x)). The field is read as the GPU reads it (:meth:`VectorField.decoded`
for ``texture_format``, clamped at the domain edges), and the noise is the periodic trilinear
reconstruction of the template, scaled by ``noise_scale``. Interpolation is always exact
(float64), so ``interpolation=`` is accepted and has no effect here.

Kernels with a negative weight or a centre weight <= 0 divide by ``sum_taken |w_j| / sum |w_j|``
instead. ``normalize=False`` steps along ``v / vmax`` itself (steps ``h |v| / vmax``), and
``orientation="line"`` blends the 8 nodes around each point after turning those opposed to the
previous step's direction (at the start: to the node of largest weighted length).
"""

from .lic import probe, trace
from .raycast import render, slice

__all__ = ["probe", "render", "slice", "trace"]
